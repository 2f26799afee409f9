# Embedded synthetic default (SPEC 2.5): no download, known future distribution.
_target_: stochmotion.data.datamodule.MotionDataModule
dataset: synthetic
source: null
cache_dir: ${paths.cache_dir}
n_observed: 16
n_predicted: 60
batch_size: 64  # the global batch: with N DDP ranks, batch_size / N windows on each
windows_per_epoch: 3200
val_windows: 640
odd_frame_augmentation: false
val_fraction: 0.1
val_subjects: null
num_workers: 0
seed: ${oc.select:seed,0}  # training-window order; the run's seed when there is one
synthetic:
  n_train: 4000
  n_val: 500
  n_test: 500
  noise_std: 0.01
  seed: 0  # the dataset itself: fixed, so every run sees the same data
sha256: null
root_rotation: increments  # joint 0's quaternion: the release's per-frame root rotation (stochmotion.data.root_rotation)
