# @package _global_
# experiment=cpu_long_short_tf at 256 hidden units (the capacity point of the fair comparison:
# does Yan's posterior collapse, or its diversity fall, as the decoder grows?). Everything else is
# cpu_long_short_tf's. On 2 CPU cores a run takes longer than a working session (docs/performance.md);
# on a GPU minutes. python train.py experiment=cpu_long_short_tf_h256 conditioning=yan
defaults:
  - cpu_long_short_tf

model:
  hidden_size: 256
