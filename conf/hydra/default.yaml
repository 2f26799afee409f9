# Hydra's own settings: where runs go. A resumed run keeps writing into its own
# directory; Hydra's logs of the resumption go to RUN_DIR/resumed/<time>.
run:
  dir: ${stochmotion_run_dir:${resume},runs/${now:%Y-%m-%d_%H-%M-%S}_${hydra:runtime.choices.conditioning},${now:%Y-%m-%d_%H-%M-%S}}
sweep:
  dir: multirun/${now:%Y-%m-%d_%H-%M-%S}
  subdir: ${hydra.job.num}_${hydra:runtime.choices.conditioning}
job:
  chdir: false
# With several processes (docs/training.md) only global rank 0 writes Hydra's record
# (.hydra/) and train.log; the other ranks log to the console only.
output_subdir: ${stochmotion_on_rank_zero:.hydra,null}
job_logging:
  handlers:
    file:
      filename: ${stochmotion_log_file:${hydra.runtime.output_dir}/${hydra.job.name}.log}
