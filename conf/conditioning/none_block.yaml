# Ablation: the deterministic GRU with Mix-and-Match's h_t -> h_z block, h_z = block(h_t), so that
# Table 3's comparison is not one of capacity. python train.py conditioning=none_block
defaults:
  - none
  - _self_
capacity_block: true
report:
  label: Deterministic GRU, with the h_t -> h_z block (ablation)
  colour: "#c7c7c7"
  order: 6
  rows: [table3]
  ablation: true
