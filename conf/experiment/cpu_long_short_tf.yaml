# @package _global_
# experiment=cpu_long with teacher forcing over after 2 epochs (100 iterations), as in cpu_small;
# everything else, KL annealing and curriculum included, is cpu_long's.
# python train.py experiment=cpu_long_short_tf conditioning=mixmatch
defaults:
  - cpu_long

model:
  teacher_forcing_epochs: 2
