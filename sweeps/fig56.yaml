# @package _global_
# Figures 5-6: latent diversity (Fig. 5), diversity and quality (Fig. 6) over training, on
# Human3.6M. The training_curves callback (conf/callbacks/training_curves.yaml) measures the
# model at every periodic checkpoint -> RUN_DIR/curves.csv; the driver then adds the Quality of
# every periodic checkpoint (python -m stochmotion.evaluation.curves RUN_DIR --quality).
#
#   make sweep-fig56 SCALE=cpu_small JOBS=2
#   python train.py -m 'hydra.searchpath=[file://.]' +sweeps=fig56 experiment=cpu_small seed=0
defaults:
  - /callbacks/training_curves@callbacks
sweep:
  name: fig56
  tables: []
  figures: [fig5, fig6]
  quality_curves: true
hydra:
  sweeper:
    params:
      data: h36m
      # The schemes of conf/conditioning whose `report:` names these tables or figures.
      conditioning: ${stochmotion_schemes:${sweep.tables},${sweep.figures}}
      seed: "0"
  sweep:
    dir: runs/sweeps/fig56/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra:runtime.choices.data}_${hydra:runtime.choices.conditioning}_seed${seed}
