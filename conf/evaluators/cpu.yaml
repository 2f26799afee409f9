# The learned evaluators' sizes at CPU scale (docs/evaluators.md): a few minutes on 2 cores.
# evaluate.py's default (conf/evaluate.yaml, `evaluators=paper` for the other sizes; an
# experiment's `eval.evaluators` names its own) and `python -m stochmotion.evaluators ... --scale cpu`.
# They are also the defaults of ActionClassifierConfig and QualityClassifierConfig in Python.
action:  # the action classifier of the Inception Score (stochmotion.evaluators.action)
  n_frames: 60  # clip length: the predicted horizon (2.4 s at 25 Hz)
  channels: [32, 16, 16, 32, 64, 128]  # conv1..conv6, half of HCN's
  hidden: 128  # fc7 (HCN: 256)
  dropout: 0.3
  epochs: 8
  batch_size: 64
  lr: 0.002
  weight_decay: 0.0001
  n_train_windows: 8000  # null: every training window
  n_val_windows: 1000
quality:  # the real-vs-generated classifier of Quality (stochmotion.evaluators.quality)
  n_per_class: 2000  # the command line's real = generated motions (evaluate.py: quality_n)
  hidden_size: 128
  n_layers: 1
  epochs: 10
  batch_size: 64
  lr: 0.001
  weight_decay: 0.0
