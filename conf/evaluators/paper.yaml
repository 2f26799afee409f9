# The learned evaluators' sizes at paper scale (docs/evaluators.md): HCN's widths, many more
# windows and epochs; meant for a GPU (--device cuda). `python -m stochmotion.evaluators ... --scale paper`,
# `python evaluate.py ... evaluators=paper`, or `eval.evaluators: paper` in an experiment.
action:
  n_frames: 60
  channels: [64, 32, 32, 64, 128, 256]  # HCN's
  hidden: 256
  dropout: 0.5
  epochs: 30
  batch_size: 64
  lr: 0.001
  weight_decay: 0.0001
  n_train_windows: 50000
  n_val_windows: 5000
quality:
  n_per_class: 25000
  hidden_size: 512
  n_layers: 1
  epochs: 20
  batch_size: 128
  lr: 0.001
  weight_decay: 0.0
