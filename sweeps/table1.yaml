# @package _global_
# Table 1: quality and diversity of the stochastic schemes on Human3.6M and CMU (SPEC 5).
#
#   make sweep-table1 SCALE=cpu_small JOBS=2      # train, evaluate, report
#   make sweep-table1 SCALE=paper LAUNCHER=slurm SLURM_ARGS="hydra.launcher.partition=gpu"
#
# The Hydra multirun it stands for (what `make` runs first; see sweeps/README.md):
#   python train.py -m 'hydra.searchpath=[file://.]' +sweeps=table1 experiment=cpu_small seed=0,1,2
# Axes: data x conditioning x seed. The scale is the experiment (cpu_small | paper); seeds
# given on the command line replace the default below.
sweep:
  name: table1
  tables: [table1]
  figures: []
  quality_curves: false  # Quality of every periodic checkpoint (Fig. 6)
hydra:
  sweeper:
    params:
      data: h36m,cmu
      # The schemes of conf/conditioning whose `report:` names these tables or figures.
      conditioning: ${stochmotion_schemes:${sweep.tables},${sweep.figures}}
      seed: "0"
  sweep:
    dir: runs/sweeps/table1/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra:runtime.choices.data}_${hydra:runtime.choices.conditioning}_seed${seed}
