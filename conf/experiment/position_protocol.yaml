# @package _global_
# The position protocol of DLow, GSPS, BeLFusion and HumanMAC (SPEC 4.4, data=h36m_positions):
# Human3.6M at 50 Hz, 25 observed -> 100 predicted frames, evaluated as 17-joint positions at
# K = 50 (python -m stochmotion.evaluation.positions). The literature's own size: 128-unit GRUs,
# batch 64 (DLow's models: about 39K iterations); 10K iterations here, the most that trains a
# pair of runs on 2 CPU cores within one sitting. The backbone predicts rotations (quaternions),
# the root's relative to each window's last observed frame (conf/data/h36m_positions.yaml), and
# its positions come through forward kinematics. Schedules as cpu_long's (the paper
# configuration's scaled to the length of training): teacher forcing reaches 0 at 20 % of
# training (2K iterations = 40 epochs of 50), the KL weight's logistic midpoint at 2K with
# 10x the paper's steepness, the curriculum of variation over the first 4K.
# python train.py experiment=position_protocol conditioning=mixmatch
defaults:
  - override /data: h36m_positions

data:
  n_observed: 25
  n_predicted: 100
  batch_size: 64
  windows_per_epoch: 3200  # 50 iterations an epoch
  val_windows: 640

model:
  compile: true  # the exact fast path (docs/performance.md); model.compile=false for eager
  hidden_size: 128
  lr: 1.0e-3
  teacher_forcing_epochs: 40  # P_tf reaches 0 at 2K of 10K iterations
  kl_annealing:
    steepness: 0.005
    midpoint: 2000
  curriculum:
    start_step: 0
    end_step: 4000

trainer:
  max_steps: 10000
  max_epochs: -1
  max_time: null
  gradient_clip_val: 5.0
  check_val_every_n_epoch: 20
  log_every_n_steps: 50

callbacks:
  periodic_checkpoint:
    every_n_train_steps: 2000

# The scale of the position protocol's reproduction (`--scale position_protocol`): every scheme
# trained, each run evaluated by python -m stochmotion.evaluation.positions (K = 50 over every
# test window), zero velocity on the protocol's 48-vectors as the reference row. Its runs go to
# RUNS/h36m_positions/position_protocol/<method>-seed<n>; those of the extra setting, the root's
# rotation as the release's increments, to RUNS/h36m_positions/position_protocol_root_increments/.
scale:
  protocol: positions
  seeds: [0]
  settings: [position_protocol]
  extra_settings: [position_protocol_root_increments]
