# Zero-velocity baseline (SPEC 3.2): repeats the last observed pose; not trained.
_target_: stochmotion.baselines.zero_velocity.ZeroVelocity
# How tables, figures and sweeps show it (stochmotion.methods; not passed to the class).
report:
  label: Zero-velocity
  order: 2
  rows: [table3]
  references: [table1]
  figures: []
