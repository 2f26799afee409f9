# Random streams re-seeded from (seed, epoch) every epoch and kept in checkpoints: exact resume.
rng_state:
  _target_: stochmotion.training.callbacks.RNGState
  seed: ${seed}
