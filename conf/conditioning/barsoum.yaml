# Barsoum et al. (HP-GAN style): h_z = h_t + W z, no posterior, KL = 0.
_target_: stochmotion.baselines.barsoum.AdditiveNoise
noise_size: null  # null: the hidden size
# How tables, figures and sweeps show it (stochmotion.methods; not passed to the class).
report:
  label: Barsoum et al. (additive noise)
  colour: "#ff7f0e"
  order: 30
  rows: [table1, table2]
  figures: [fig5, fig6]
