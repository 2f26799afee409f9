# @package _global_
# experiment=position_protocol with joint 0's quaternion the release's per-frame root rotation
# (data.root_rotation=increments, the representation of the protocol's first rows) instead of the
# root's orientation relative to each window's last observed frame; everything else is
# position_protocol's. The reproduction trains it only when asked:
# make reproduce-positions SETTINGS=position_protocol_root_increments
# python train.py experiment=position_protocol_root_increments conditioning=mixmatch
defaults:
  - position_protocol

data:
  root_rotation: increments
