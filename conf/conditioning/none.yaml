# The deterministic GRU: h_z = h_t.
_target_: stochmotion.baselines.deterministic.Deterministic
capacity_block: false  # true: h_z = block(h_t), Mix-and-Match's h_t -> h_z block (an ablation)
# How tables, figures and sweeps show it (stochmotion.methods; not passed to the class).
report:
  label: Deterministic GRU
  colour: "#7f7f7f"
  order: 5
  rows: [table3]
  figures: []
