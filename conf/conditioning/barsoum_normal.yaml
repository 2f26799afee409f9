# Ablation: Barsoum's scheme with the noise of earlier versions of this platform, z ~ N(0, I) of
# the hidden size and W with PyTorch's default initialisation (an initial perturbation some 900x
# HP-GAN's). python train.py conditioning=barsoum_normal
defaults:
  - barsoum
  - _self_
noise: normal
noise_size: null
init_std: null
report:
  label: Barsoum et al., N(0, I) noise (ablation)
  colour: "#ffbb78"
  order: 31
  rows: [table1]
  ablation: true
