# The shared backbone (SPEC 3.1); sizes for a CPU run, experiment/paper_*.yaml has the paper's.
_target_: stochmotion.model.Backbone
skeleton: ${data.dataset}
n_predicted: ${data.n_predicted}
hidden_size: 128
lr: 1.0e-3
# P_tf falls linearly from 1 (epoch 0) to 0 at this epoch.
teacher_forcing_epochs: 2
# KL weight 1 / (1 + exp(-steepness * (step - midpoint))).
kl_annealing:
  steepness: 0.02
  midpoint: 200
# Mix-and-Match's curriculum of variation: c from 0 to n between these steps.
curriculum:
  start_step: 0
  end_step: 300
rot_weight: 1.0
skl_weight: 1.0
# Hold the rotations that are constant in the training data (SPEC 3.1): constant joints keep
# their value, exp-map columns constant at zero keep their quaternion component at zero.
# false predicts every joint freely (an ablation). train.py fills in model.constants.
hold_constant: true
# The exact fast path: decoder steps, losses and the samples' forward kinematics through
# torch.compile (docs/performance.md). On in experiment=cpu_small, cpu_long and paper_*.
compile: false
# Decoder steps per compiled graph (model.compile): longer graphs make fewer calls and take
# longer to compile; results do not depend on it.
decode_chunk: 10
