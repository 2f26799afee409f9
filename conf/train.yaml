# Training entry point: python train.py conditioning=<mixmatch|yan|walker|barsoum|none>
# Every option is listed in docs/training.md.
defaults:
  - _self_
  - data: synthetic
  - model: backbone
  - conditioning: mixmatch
  - trainer: cpu
  - logger: csv
  - callbacks: default
  - paths: default
  - hydra: default
  # experiment configs override the above, e.g. experiment=paper_h36m
  - experiment: null
  # machine-specific overrides, not committed (conf/local/default.yaml)
  - optional local: default

task_name: train
# The method's name in results (metrics.json, tables); null: the conditioning config's name.
method: null
seed: 0
# A run directory to continue in place from its checkpoints/last.ckpt.
resume: null
# Replace the run already in the run directory instead of refusing to start.
overwrite: false
# Where this run writes config.yaml, checkpoints/, csv/ and metrics.json.
run_dir: ${hydra:runtime.output_dir}
# Several processes (trainer=ddp; docs/training.md "Several processes").
distributed:
  # How long the ranks wait for each other: at start-up for rank 0's run directory, and in
  # every collective of the process group (a rank that hangs fails the job after this long).
  timeout_s: 300

# Refuse an existing run directory before Hydra writes into it; end a sweep with failed
# jobs with a non-zero status (docs/reliability.md).
hydra:
  callbacks:
    run_guard:
      _target_: stochmotion.training.guard.RunGuard
