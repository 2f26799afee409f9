# Fig. 5-6: latent diversity and diversity on fixed validation conditions every N training
# steps (the periodic checkpoints' interval) -> RUN_DIR/curves.csv (stochmotion.evaluation.curves).
# Add it to the default callbacks: python train.py 'callbacks=[default,training_curves]'
# Quality over training comes afterwards from the periodic checkpoints:
#   python -m stochmotion.evaluation.curves RUN_DIR --quality
training_curves:
  _target_: stochmotion.evaluation.curves.TrainingCurves
  path: ${run_dir}/curves.csv
  every_n_train_steps: ${callbacks.periodic_checkpoint.every_n_train_steps}
  n_conditions: 50  # SPEC 5: N = 50 conditions
  k: 50             # and K = 50 samples each
  seed: 0
  at_start: true
