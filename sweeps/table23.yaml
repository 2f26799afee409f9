# @package _global_
# Tables 2-3: best-of-50 Euler-angle error (S-MSE, SPEC 5) on the standard Human3.6M windows
# (SPEC 4.1). Table 2 compares the stochastic schemes; Table 3 puts Mix-and-Match, the
# deterministic GRU (conditioning=none) and the zero-velocity baseline (evaluated by the driver,
# not trained) beside the published rows of reports/literature.csv.
#
#   make sweep-table23 SCALE=cpu_small JOBS=2
#   python train.py -m 'hydra.searchpath=[file://.]' +sweeps=table23 experiment=cpu_small seed=0
sweep:
  name: table23
  tables: [table2, table3]
  figures: []
  quality_curves: false
hydra:
  sweeper:
    params:
      data: h36m
      # The schemes of conf/conditioning whose `report:` names these tables or figures.
      conditioning: ${stochmotion_schemes:${sweep.tables},${sweep.figures}}
      seed: "0"
  sweep:
    dir: runs/sweeps/table23/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra:runtime.choices.data}_${hydra:runtime.choices.conditioning}_seed${seed}
