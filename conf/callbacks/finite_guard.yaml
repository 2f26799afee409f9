# Stop at the first NaN or inf in the loss or the gradients, naming the step and the last
# good checkpoint, before the optimiser step and before any checkpoint of the broken state.
finite_guard:
  _target_: stochmotion.training.callbacks.FiniteGuard
  check_gradients: true
