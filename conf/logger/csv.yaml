# Always on: RUN_DIR/csv/metrics.csv.
csv:
  _target_: stochmotion.training.loggers.ResumableCSVLogger  # appends when a run is resumed
  save_dir: ${run_dir}
  name: csv
  version: ""
