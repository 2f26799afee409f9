# @package _global_
# About a minute on 2 CPU cores: a small synthetic set, a 64-unit model, 3 x 10 steps.
# python train.py experiment=smoke conditioning=walker
data:
  windows_per_epoch: 640
  val_windows: 128
  synthetic:
    n_train: 400
    n_val: 100
    n_test: 100

model:
  hidden_size: 64
  teacher_forcing_epochs: 1
  kl_annealing:
    steepness: 0.2
    midpoint: 15
  curriculum:
    start_step: 0
    end_step: 20

trainer:
  max_epochs: 3
  max_time: "00:00:01:30"
  log_every_n_steps: 2

callbacks:
  periodic_checkpoint:
    every_n_train_steps: 10

# evaluate.py's options for these runs (the command line overrides them): a few samples of a few
# conditions, no learned evaluator. See stochmotion.scales.
eval:
  k: 4
  n_conditions: 6
  euler_k: 4
  inception: false
  quality: false

# The scale smoke of the drivers (`--scale smoke`): minutes in all, for tests of the machinery; the
# numbers mean nothing. Its runs are this experiment shrunk further on the command line (`train`).
scale:
  seeds: [0]
  train:
    - data.windows_per_epoch=128
    - data.val_windows=32
    - trainer.max_epochs=2
    - model.hidden_size=16
    - trainer.enable_progress_bar=false
    - trainer.enable_model_summary=false
    - callbacks.periodic_checkpoint.every_n_train_steps=2
  curves_train: [callbacks.training_curves.n_conditions=6, callbacks.training_curves.k=4]
  curves: {n_conditions: 6, k: 4, quality_n: 16, quality_epochs: 1}
