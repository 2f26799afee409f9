# Barsoum et al. (HP-GAN): h_z = h_t + W z, no posterior (KL and Tr KL N/A), the noise as the
# original HP-GAN code draws it (baselines/barsoum.py, SPEC 3.2).
_target_: stochmotion.baselines.barsoum.AdditiveNoise
noise_size: 128     # dim z (null: the hidden size)
noise: uniform      # z ~ U(-noise_scale, noise_scale) in training and sampling; normal: N(0, I) (an ablation)
noise_scale: 0.1
init_std: 1.0e-3    # W from a normal of this std truncated at 2 std; null: PyTorch's default (an ablation)
capacity_block: false  # true: h_z = block(h_t + W z), Mix-and-Match's h_t -> h_z block (an ablation)
# How tables, figures and sweeps show it (stochmotion.methods; not passed to the class).
report:
  label: Barsoum et al. (additive noise)
  colour: "#ff7f0e"
  order: 30
  rows: [table1, table2]
  figures: [fig5, fig6]
