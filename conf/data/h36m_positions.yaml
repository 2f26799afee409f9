# The Human3.6M position protocol of DLow, GSPS, BeLFusion and HumanMAC (SPEC 4.4,
# stochmotion.data.positions): the exponential-map release at its 50 Hz, 25 observed and 100
# predicted frames. Point data.source at your copy: the release's zip, its unpacked folder, or a URL.
defaults:
  - synthetic
  - _self_

dataset: h36m_positions
source: ${paths.data_dir}/h3.6m.zip
n_observed: 25
n_predicted: 100
downsample: 1  # the release's 50 Hz
train_subjects: [1, 5, 6, 7, 8]
test_subjects: [9, 11]
# Corrupted in the D3 data the protocol reads; its S11 directions is the release's directions_1.
excluded_sequences: [S11/directions_2]
# A sequence in both splits loses its test copy: S11 sittingdown_2 of the circulating copies is
# S5's genuine take (its length matches neither of S11's takes in the D3 data).
duplicates: drop_test
# Validation (the protocol has none): the last 10 % of every training sequence (S1, S5, S6, S7,
# S8), never overlapping the frames training windows are drawn from; S9 and S11 stay out.
val_fraction: 0.1
val_subjects: null
odd_frame_augmentation: false  # no odd-frame copy at the full rate
windows_per_epoch: 6400
# Joint 0's quaternion in every window: the root's orientation relative to the window's last
# observed frame (stochmotion.data.root_rotation), so that a predicted frame's heading error stays
# that frame's; `increments` gives the release's per-frame rotation, which the protocol's positions
# integrate over the 100 predicted frames (the rows of reports/position_protocol say both).
root_rotation: relative
synthetic: null
