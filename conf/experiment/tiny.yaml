# @package _global_
# The tests' run (tests/conftest.py TINY_TRAIN): experiment=smoke shrunk to two epochs of two steps
# on 40 synthetic sequences of 16 -> 8 frames, GRUs of 16, a periodic checkpoint every 2 steps.
# Seconds on one core; its numbers mean nothing. Evaluated with smoke's `eval:` block.
# python train.py experiment=tiny conditioning=walker
defaults:
  - smoke

data:
  n_predicted: 8
  batch_size: 16
  windows_per_epoch: 32
  val_windows: 16
  synthetic:
    n_train: 40
    n_val: 8
    n_test: 8

model:
  hidden_size: 16

trainer:
  max_epochs: 2
  enable_progress_bar: false
  enable_model_summary: false

callbacks:
  periodic_checkpoint:
    every_n_train_steps: 2
