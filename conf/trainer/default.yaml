# Settings shared by every trainer config.
_target_: lightning.pytorch.Trainer
default_root_dir: ${run_dir}
max_epochs: 10
max_steps: -1
# Stop cleanly (with checkpoints and metrics.json) after this long; null for no limit.
max_time: "00:00:04:15"
accelerator: cpu
devices: 1
num_nodes: 1
gradient_clip_val: 5.0
# 32-true, or bf16-mixed: the forward pass and losses under bfloat16 autocast (docs/performance.md).
precision: 32-true
gradient_clip_algorithm: norm
log_every_n_steps: 5
check_val_every_n_epoch: 1
num_sanity_val_steps: 1
enable_progress_bar: true
enable_model_summary: true
deterministic: false
# The datamodule shards the windows over DDP ranks itself (stochmotion.data.datamodule).
use_distributed_sampler: false
