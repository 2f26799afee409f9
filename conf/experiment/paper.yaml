# @package _global_
# The paper's setting (SPEC 3.1) on the dataset that `data=` selects (Human3.6M unless told):
# `experiment=paper data=cmu` is experiment/paper_cmu.yaml. The sweeps (sweeps/) use it as
# SCALE=paper, with the dataset as a sweep axis.
defaults:
  - paper_h36m

# The scale paper of the sweeps (`--scale paper`, docs/reports.md): 3 seeds; the fig56 sweep keeps a
# periodic checkpoint every 2000 steps for its curves. Its `eval:` block is paper_h36m's.
scale:
  seeds: [0, 1, 2]
  curves_train: [callbacks.periodic_checkpoint.every_n_train_steps=2000]
  curves: {n_conditions: 50, k: 50, quality_n: 5000, quality_epochs: 10}
