# @package _global_
# A long CPU scale whose schedules end well before it does (fidelity check of the paper's claims):
# Human3.6M, 128-unit GRUs, batch 64, 16 -> 60 frames, 20K iterations (the paper: 100K).
# The paper configuration's schedules (experiment/paper_h36m.yaml) scaled by 20K / 100K:
# teacher forcing reaches 0 at 20 % of training (4K iterations = 80 epochs of 50), the KL weight's
# logistic midpoint at 4K with 5x the steepness, the curriculum of variation over the first 8K.
# experiment=cpu_long_short_tf is the same with teacher forcing over after 2 epochs (as cpu_small).
# Validation every 20 epochs (1000 iterations), periodic checkpoints every 2000 for Figures 5-6.
# python train.py experiment=cpu_long conditioning=mixmatch
defaults:
  - override /data: h36m

data:
  n_observed: 16
  n_predicted: 60
  batch_size: 64
  windows_per_epoch: 3200  # 50 iterations an epoch
  val_windows: 640

model:
  compile: true  # the exact fast path (docs/performance.md); model.compile=false for eager
  hidden_size: 128
  lr: 1.0e-3
  teacher_forcing_epochs: 80  # P_tf reaches 0 at 4K of 20K iterations
  kl_annealing:
    steepness: 0.0025
    midpoint: 4000
  curriculum:
    start_step: 0
    end_step: 8000

trainer:
  max_steps: 20000
  max_epochs: -1
  max_time: null
  gradient_clip_val: 5.0
  check_val_every_n_epoch: 20
  log_every_n_steps: 50

callbacks:
  periodic_checkpoint:
    every_n_train_steps: 2000

# evaluate.py's options for these runs (and those of cpu_long_short_tf*, which build on this
# file); the command line overrides them. As cpu_small's. See stochmotion.scales.
eval:
  k: 50
  n_conditions: 50
  euler_k: 50
  quality_n: 2000

# The scale cpu_long of the reproduction (`--scale cpu_long`, `make reproduce-cpu-long`): Human3.6M
# under its two teacher-forcing lengths, side by side, and the capacity point when named.
scale:
  seeds: [0]
  settings: [cpu_long, cpu_long_short_tf]
  extra_settings: [cpu_long_short_tf_h256]  # 256 units: trained only with --settings cpu_long_short_tf_h256
  curves: {n_conditions: 50, k: 50, quality_n: 500, quality_epochs: 5}
