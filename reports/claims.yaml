# The paper's claims that our tables can test (python -m stochmotion.reports writes
# OUT/claims.{md,csv} from them; stochmotion.reports.claims). Each claim says that `better` beats
# `worse` on `column` of `table`: higher is better where `higher: true`, lower otherwise. `groups`
# are the table's column groups the claim is about (Table 1: datasets; Tables 2-3: actions, whose
# per-seed values are averaged first); `paper` is what the paper prints, as the evidence for the
# claim's direction (Aliakbarian et al., CVPR 2020, Tables 1-3).
# Verdict: the 95 % Welch interval of the difference over seeds excludes 0 in the claimed
# direction (supported) or in the other (contradicted); otherwise inconclusive.
claims:
  - id: diversity_over_yan
    text: Mix-and-Match is more diverse than Yan et al.
    table: table1
    column: diversity
    groups: [h36m, cmu]
    better: mixmatch
    worse: yan
    higher: true
    paper: "H3.6M 3.52 vs 0.26, CMU 2.63 vs 0.41"
  - id: diversity_over_barsoum
    text: Mix-and-Match is more diverse than Barsoum et al.
    table: table1
    column: diversity
    groups: [h36m, cmu]
    better: mixmatch
    worse: barsoum
    higher: true
    paper: "H3.6M 3.52 vs 0.48, CMU 2.63 vs 0.43"
  - id: diversity_over_walker_h36m
    text: Mix-and-Match is more diverse than Walker et al. on Human3.6M
    table: table1
    column: diversity
    groups: [h36m]
    better: mixmatch
    worse: walker
    higher: true
    paper: "3.52 vs 1.7 (on CMU the paper has Walker's higher, 3.0 vs 2.63)"
  - id: quality_over_walker
    text: Mix-and-Match's motion is more realistic than Walker et al.'s
    table: table1
    column: quality
    groups: [h36m, cmu]
    better: mixmatch
    worse: walker
    higher: true
    paper: "H3.6M 0.42 vs 0.13, CMU 0.46 vs 0.18"
  - id: inception_over_yan
    text: Mix-and-Match has a higher Inception Score than Yan et al.
    table: table1
    column: inception_score
    groups: [h36m, cmu]
    better: mixmatch
    worse: yan
    higher: true
    paper: "H3.6M 7.3 vs 1.9, CMU 9.0 vs 2.4"
  - id: inception_over_barsoum
    text: Mix-and-Match has a higher Inception Score than Barsoum et al.
    table: table1
    column: inception_score
    groups: [h36m, cmu]
    better: mixmatch
    worse: barsoum
    higher: true
    paper: "H3.6M 7.3 vs 2.1, CMU 9.0 vs 2.0"
  - id: kl_over_yan
    text: Yan et al.'s posterior collapses (test KL) where Mix-and-Match's does not
    table: table1
    column: kl_test
    groups: [h36m, cmu]
    better: mixmatch
    worse: yan
    higher: true
    paper: "H3.6M 2.03 vs 0.06, CMU 2.92 vs 0.08"
  - id: train_kl_over_yan
    text: Yan et al.'s training KL collapses where Mix-and-Match's does not
    table: table1
    column: kl_train
    groups: [h36m, cmu]
    better: mixmatch
    worse: yan
    higher: true
    paper: "H3.6M 1.98 vs 0.08, CMU 2.2 vs 0.01"
  - id: euler_80_over_yan
    text: Mix-and-Match's best-of-K Euler error at 80 ms is lower than Yan et al.'s (mean over the actions)
    table: table2
    column: "80"
    groups: [walking, eating, smoking, discussion]
    better: mixmatch
    worse: yan
    higher: false
    paper: "walking 0.33 vs 0.73, eating 0.23 vs 0.68, smoking 0.23 vs 1.00, discussion 0.25 vs 0.80"
  - id: euler_1000_over_yan
    text: Mix-and-Match's best-of-K Euler error at 1000 ms is lower than Yan et al.'s (mean over the actions)
    table: table2
    column: "1000"
    groups: [walking, eating, smoking, discussion]
    better: mixmatch
    worse: yan
    higher: false
    paper: "walking 0.68 vs 1.05, eating 0.91 vs 1.38, smoking 1.25 vs 1.99, discussion 1.30 vs 1.69"
  - id: euler_1000_over_walker
    text: Mix-and-Match's best-of-K Euler error at 1000 ms is lower than Walker et al.'s (mean over the actions)
    table: table2
    column: "1000"
    groups: [walking, eating, smoking, discussion]
    better: mixmatch
    worse: walker
    higher: false
    paper: "walking 0.68 vs 1.60, eating 0.91 vs 1.54, smoking 1.25 vs 2.03, discussion 1.30 vs 1.85"
  - id: euler_1000_over_barsoum
    text: Mix-and-Match's best-of-K Euler error at 1000 ms is lower than Barsoum et al.'s (mean over the actions)
    table: table2
    column: "1000"
    groups: [walking, eating, smoking, discussion]
    better: mixmatch
    worse: barsoum
    higher: false
    paper: "walking 0.68 vs 1.07, eating 0.91 vs 1.12, smoking 1.25 vs 1.84, discussion 1.30 vs 1.71"
  - id: euler_1000_over_deterministic
    text: Mix-and-Match's best-of-K Euler error at 1000 ms is lower than the deterministic GRU's (mean over the actions)
    table: table3
    column: "1000"
    groups: [walking, eating, smoking, discussion]
    better: mixmatch
    worse: none
    higher: false
    paper: "against the GRU of Martinez et al.: walking 0.68 vs 1.03, eating 0.91 vs 1.08, smoking 1.25 vs 1.50, discussion 1.30 vs 1.69"
