task_name: train
method: mixmatch
seed: 2
resume: null
overwrite: false
run_dir: /work/runner/runs/cpu_long/h36m/cpu_long/mixmatch-seed2
distributed:
  timeout_s: 300
data:
  _target_: stochmotion.data.datamodule.MotionDataModule
  dataset: h36m
  source: ../shared/data/h3.6m.zip
  cache_dir: /work/main/.cache/stochmotion
  n_observed: 16
  n_predicted: 60
  batch_size: 64
  windows_per_epoch: 3200
  val_windows: 640
  odd_frame_augmentation: true
  val_fraction: 0.1
  val_subjects: null
  num_workers: 0
  seed: 2
  synthetic: null
  sha256: null
  root_rotation: increments
model:
  _target_: stochmotion.model.Backbone
  skeleton: h36m
  n_predicted: 60
  hidden_size: 128
  lr: 0.001
  teacher_forcing_epochs: 80
  kl_annealing:
    steepness: 0.0025
    midpoint: 4000
  curriculum:
    start_step: 0
    end_step: 8000
  rot_weight: 1.0
  skl_weight: 1.0
  hold_constant: true
  compile: true
  decode_chunk: 10
conditioning:
  _target_: stochmotion.mixmatch.MixAndMatch
  alpha: 0.5
  posterior_future_at_indices: false
  placement: position
  latent_size: null
  report:
    label: Mix-and-Match
    colour: '#d62728'
    order: 40
    rows:
    - table1
    - table2
    - table3
    figures:
    - fig4
    - fig5
    - fig6
trainer:
  _target_: lightning.pytorch.Trainer
  default_root_dir: /work/runner/runs/cpu_long/h36m/cpu_long/mixmatch-seed2
  max_epochs: -1
  max_steps: 20000
  max_time: null
  accelerator: cpu
  devices: 1
  num_nodes: 1
  gradient_clip_val: 5.0
  precision: 32-true
  gradient_clip_algorithm: norm
  log_every_n_steps: 50
  check_val_every_n_epoch: 20
  num_sanity_val_steps: 1
  enable_progress_bar: true
  enable_model_summary: true
  deterministic: false
  use_distributed_sampler: false
logger:
  csv:
    _target_: stochmotion.training.loggers.ResumableCSVLogger
    save_dir: /work/runner/runs/cpu_long/h36m/cpu_long/mixmatch-seed2
    name: csv
    version: ''
callbacks:
  model_checkpoint:
    _target_: stochmotion.training.callbacks.BestAndLastCheckpoint
    dirpath: /work/runner/runs/cpu_long/h36m/cpu_long/mixmatch-seed2/checkpoints
    filename: best
    monitor: val/elbo
    mode: min
    save_top_k: 1
    save_last: true
    auto_insert_metric_name: false
  periodic_checkpoint:
    _target_: lightning.pytorch.callbacks.ModelCheckpoint
    dirpath: /work/runner/runs/cpu_long/h36m/cpu_long/mixmatch-seed2/checkpoints/periodic
    filename: step{step:07d}
    every_n_train_steps: 2000
    save_top_k: -1
    save_last: false
    auto_insert_metric_name: false
    enable_version_counter: false
  rng_state:
    _target_: stochmotion.training.callbacks.RNGState
    seed: 2
  finite_guard:
    _target_: stochmotion.training.callbacks.FiniteGuard
    check_gradients: true
  training_curves:
    _target_: stochmotion.evaluation.curves.TrainingCurves
    path: /work/runner/runs/cpu_long/h36m/cpu_long/mixmatch-seed2/curves.csv
    every_n_train_steps: 2000
    n_conditions: 50
    k: 50
    seed: 0
    at_start: true
paths:
  cache_dir: /work/main/.cache/stochmotion
  data_dir: ../shared/data
eval:
  k: 50
  n_conditions: 50
  euler_k: 50
  quality_n: 2000
scale:
  seeds:
  - 0
  settings:
  - cpu_long
  - cpu_long_short_tf
  extra_settings:
  - cpu_long_short_tf_h256
  curves:
    n_conditions: 50
    k: 50
    quality_n: 500
    quality_epochs: 5
