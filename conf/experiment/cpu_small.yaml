# @package _global_
# A scaled setting that trains on real Human3.6M in about 6-12 minutes on 2 CPU cores:
# 128-unit GRUs (paper: 1024), batch 64, the paper's 16 -> 60 frames at 25 Hz,
# 30 epochs of 50 iterations = 1500 iterations (paper: 100K), 640 validation windows;
# schedules shortened to match. No time limit: every run has its 1500 iterations, whatever the machine
# and its load (a clock-bound stop would make runs of different seeds or machines differ in length).
# python train.py experiment=cpu_small conditioning=mixmatch
defaults:
  - override /data: h36m

data:
  n_observed: 16
  n_predicted: 60
  batch_size: 64
  windows_per_epoch: 3200
  val_windows: 640

model:
  compile: true  # the exact fast path (docs/performance.md); model.compile=false for eager
  hidden_size: 128
  lr: 1.0e-3
  teacher_forcing_epochs: 2  # mostly free-running: a short run cannot afford long teacher forcing
  kl_annealing:
    steepness: 0.01
    midpoint: 600
  curriculum:
    start_step: 0
    end_step: 800

trainer:
  max_epochs: 30
  max_time: null
  log_every_n_steps: 10

callbacks:
  periodic_checkpoint:
    every_n_train_steps: 250

# evaluate.py's options for these runs (`python evaluate.py run_dir=RUN` takes them from the run's
# config.yaml; the command line overrides them): K = 50 samples of N = 50 conditions, 50 samples
# per Euler window, Quality on 2000 real and 2000 generated motions. Sizes of the learned
# evaluators: conf/evaluators/cpu.yaml (evaluate.yaml's default). See stochmotion.scales.
eval:
  k: 50
  n_conditions: 50
  euler_k: 50
  quality_n: 2000

# The scale cpu_small of the sweeps and of the reproduction (`--scale cpu_small`, docs/reports.md).
scale:
  seeds: [0]
  curves: {n_conditions: 50, k: 50, quality_n: 500, quality_epochs: 5}  # the Quality curves of Fig. 6
