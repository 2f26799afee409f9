# Walker et al.: per-step noise z_k concatenated to the previous pose, KL summed over steps.
_target_: stochmotion.baselines.walker.PoseConditionedNoise
noise_size: 32
# How tables, figures and sweeps show it (stochmotion.methods; not passed to the class).
report:
  label: Walker et al. (per-step noise)
  colour: "#2ca02c"
  order: 20
  rows: [table1, table2]
  figures: [fig6]
