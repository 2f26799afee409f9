# Lightning DDP: `devices` processes on each of `num_nodes` nodes (docs/training.md,
# "Several processes"). Started by Lightning's launcher, torchrun or srun; under SLURM
# (srun, hydra/launcher=slurm) Lightning takes ranks and the master address from SLURM's
# environment. On CPU: trainer.accelerator=cpu (gloo); on GPUs: NCCL.
defaults:
  - default

strategy: ddp
accelerator: gpu
devices: 4
num_nodes: 1
sync_batchnorm: false
# The datamodule gives each rank its share of the windows itself (data.batch_size and
# data.windows_per_epoch are global); Lightning's sampler replacement would split them again.
use_distributed_sampler: false
