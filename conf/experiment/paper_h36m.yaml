# @package _global_
# The paper's setting on Human3.6M (SPEC 3.1): GRUs of 1024 units, batch 64, Adam lr 1e-3,
# 100K iterations, gradient clipping, 16 observed -> 60 predicted frames at 25 Hz.
# python train.py experiment=paper_h36m conditioning=mixmatch trainer=gpu
defaults:
  - override /data: h36m
  - override /trainer: gpu

data:
  n_observed: 16
  n_predicted: 60
  batch_size: 64
  windows_per_epoch: 6400  # 100 iterations an "epoch" (the unit of the teacher-forcing schedule)

model:
  compile: true  # the exact fast path (docs/performance.md); model.compile=false for eager
  hidden_size: 1024
  lr: 1.0e-3
  teacher_forcing_epochs: 200  # P_tf reaches 0 at 20K iterations
  kl_annealing:
    steepness: 0.0005
    midpoint: 20000
  curriculum:
    start_step: 0
    end_step: 40000

trainer:
  max_steps: 100000
  max_epochs: -1
  max_time: null
  gradient_clip_val: 5.0
  check_val_every_n_epoch: 10
  log_every_n_steps: 50

callbacks:
  periodic_checkpoint:
    every_n_train_steps: 10000

# evaluate.py's options for these runs (and for paper and paper_cmu, which build on this file);
# the command line overrides them: Quality on 25000 real and 25000 generated motions (SPEC 5).
# The learned evaluators keep conf/evaluators/cpu.yaml's sizes (evaluate.yaml's default), as every
# evaluation has so far; `evaluators: paper` here would train HCN's widths. See stochmotion.scales.
eval:
  k: 50
  n_conditions: 50
  euler_k: 50
  quality_n: 25000
