# drow-train configuration (drow_detect.train_config.TrainConfig; these values are its defaults).
# Paths are relative to the working directory.

train_data: [out/data3/train]     # DROW split folders, recordings or annotated MCAP logs
val_data: [out/data3/val]         # validation data, evaluated after every epoch
detector_config: config/detector.yaml  # classes, cutout, network and voting the model is built with
seed: 0                           # seeds data sampling, augmentation and weight init
epochs: 40                        # epochs of training
batches_per_epoch: 200            # batches per epoch (batches are sampled, so an epoch is a budget)
batch_size: 1024                  # windows per batch (the paper: 1024)
object_fraction: 0.3              # share of each batch drawn from windows near an object
flip: true                        # random left-right flip of window and target (dx negated)
target_noise: 0.05                # std s of the multiplicative offset-target noise (1 + N(0, s^2))
offset_weight: 1.0                # weight of the offset RMSE against the class NLL
optimiser:
  name: adadelta                  # adadelta (the paper) or adam
  lr: 1.0                         # learning rate (AdaDelta: a scale on its step)
  rho: 0.95                       # AdaDelta rho (the paper: 0.95)
  eps: 1.0e-7                     # AdaDelta epsilon (the paper: 1e-7)
  weight_decay: 0.0               # L2 weight decay
  schedule: constant              # constant (the paper) or cosine: lr decays along a half cosine over epochs x batches
  final_lr_factor: 0.01           # cosine: the last learning rate as a share of lr
window_dtype: float32             # training windows in memory: float32, or float16 (half the memory; temporal models)
val_max_windows: 200000           # validation windows (a fixed random subset) per epoch
num_threads: 0                    # torch intra-op threads; 0 keeps torch's default
init_weights: null                # start from this checkpoint's weights (fine-tuning); null: the paper's initialisation
real:                             # real recordings of a standing robot in the mix (drow_detect/real_windows.py)
  files: []                       # MCAP logs to train on: labelled (with /ground_truth/region) or unlabelled
  val_files: []                   # real logs whose windows give a second validation loss (a tuning file, never a validation-only one)
  share: 0.25                     # share of each batch's object and of its background draws taken from the real windows
  hard_negative_share: 0.5        # share of the real background draws picked by the model's object probability (mined hard negatives)
  hard_negative_every: 5          # re-mine the hard negatives every this many epochs
  fragment_share: 0.0             # share of the real background draws cut into fragments (seen through gaps; training.fragment_windows)
  static_tolerance_m: 0.08        # a reading within this (+ 1 % of the range) of its beam's median is static structure
  static_clear_m: 0.6             # a static beam is background only if no moving return lies within this distance
  min_static_share: 0.5           # a beam must read its median in this share of scans to have a trusted background
distill:                          # learning without forgetting: the simulated windows keep a teacher's class probabilities
  teacher: null                   # checkpoint to distil from (e.g. init_weights); null: off
  weight: 1.0                     # weight of T^2 KL(teacher || student) on the simulated windows against the class NLL
  temperature: 2.0                # softmax temperature of teacher and student
