# Ablation: Yan's concatenation with the raw z written into its fixed slots (placement=rank)
# instead of through g(z). python train.py conditioning=yan_rank
defaults:
  - yan
  - _self_
placement: rank
report:
  label: Yan et al., raw z in fixed slots (ablation)
  colour: "#aec7e8"
  order: 11
  rows: [table1]
  ablation: true
