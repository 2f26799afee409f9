# Ablation: Barsoum's scheme with Mix-and-Match's h_t -> h_z block, h_z = block(h_t + W z), so
# that a difference from Mix-and-Match is not one of capacity. python train.py conditioning=barsoum_block
defaults:
  - barsoum
  - _self_
capacity_block: true
report:
  label: Barsoum et al., with the h_t -> h_z block (ablation)
  colour: "#c49c94"
  order: 32
  rows: [table1]
  ablation: true
