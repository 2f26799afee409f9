# Yan et al. (MT-VAE style): Mix-and-Match's pipeline with I fixed to {0..n-1}.
_target_: stochmotion.baselines.yan.Concatenation
alpha: 0.5
# As for Mix-and-Match (conf/conditioning/mixmatch.yaml); with I fixed both give fixed slots.
placement: position
latent_size: null
# How tables, figures and sweeps show it (stochmotion.methods; not passed to the class).
report:
  label: Yan et al. (concatenation)
  colour: "#1f77b4"
  order: 10
  rows: [table1, table2]
  figures: [fig5, fig6]
