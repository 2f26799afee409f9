# Real motion (a reference row, not a method): the true future of each condition, looked up
# in the test sequences; Quality must give it about 0.5. Not trained.
_target_: stochmotion.baselines.real_motion.RealMotion
data: ${data}
# How tables, figures and sweeps show it (stochmotion.methods; not passed to the class).
report:
  label: Real motion
  order: 1
  rows: []
  references: [table1]
  figures: []
