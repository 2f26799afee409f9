# python evaluate.py run_dir=RUN                        -> RUN/eval/{metrics.json,samples.npz}
# python evaluate.py baseline=zero_velocity data=h36m   -> the Hydra run dir
# The evaluation options from `k` on (and `evaluators`) are a scale's: a run's config.yaml holds
# its experiment's `eval:` block (conf/experiment/*.yaml), whose values replace the ones here
# unless the command line gives them (stochmotion.scales).
defaults:
  - paths: default
  - data: h36m
  - baseline: null
  - evaluators: cpu  # the learned evaluators' sizes (conf/evaluators/; `evaluators=paper`)
  - _self_

# A training run directory (train.py's output) to evaluate; its own data config is used.
run_dir: null
# A checkpoint of that run to evaluate; null: the one `checkpoint_choice` names.
checkpoint: null
# last: the model at the end of training (the paper's "at convergence"); best: the lowest val/elbo.
# Every metric of the evaluation (a Table 1 row) comes from that one checkpoint.
checkpoint_choice: last
# Where the run's data lives now, if it moved (replaces the run's data.source).
data_source: null
# An experiment (conf/experiment/<scale>.yaml) whose `eval:` block gives the options below, e.g.
# for a baseline (`scale=smoke`); null: a run's own block (its config.yaml), or none. The command line wins.
scale: null

k: 50                 # samples per condition
n_conditions: 50      # conditions of the sample-based metrics (N)
stride: 10            # frames between windows of the test sweep (SPEC 4.3)
euler_k: 50           # samples per standard Euler window (best of K, S-MSE)
chunk: 10             # conditions sampled at once, each with all its K samples
mm_threshold: 0.5     # last-observed-pose distance for MMADE / MMFDE
inception: true       # conditional Inception Score (trains the action classifier once per dataset)
quality: true         # Quality (trains a real-vs-generated classifier per evaluation)
quality_n: 2000       # real and generated motions each (paper scale: 25000)
quality_block_frames: null  # Quality's frame-disjoint blocks, frames (null: two windows, 2 (t + T))
quality_seed: 0       # Quality: which block of each pair is real, the folds, the classifiers
quality_folds: 5      # classifiers, each holding out one fold of the block pairs: every window held out once
tr_kl_windows: 640    # Tr KL: the evaluated checkpoint's KL (no annealing weight) on this many training windows
tr_kl_seed: 0         # ... drawn, with the model's own draws, from this seed

# Replace an existing metrics.json / samples.npz instead of refusing.
overwrite: false

hydra:
  run:
    dir: ${stochmotion_eval_dir:${run_dir},runs/eval/${hydra:runtime.choices.baseline}-${data.dataset}/${now:%Y-%m-%d_%H-%M-%S},${now:%Y-%m-%d_%H-%M-%S}}
  job:
    chdir: false
