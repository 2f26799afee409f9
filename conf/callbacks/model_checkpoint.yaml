# RUN_DIR/checkpoints/best.ckpt (lowest val/elbo) and last.ckpt (the latest validation, for resume=).
model_checkpoint:
  _target_: stochmotion.training.callbacks.BestAndLastCheckpoint
  dirpath: ${run_dir}/checkpoints
  filename: best
  monitor: val/elbo
  mode: min
  save_top_k: 1
  save_last: true
  auto_insert_metric_name: false
