# The recipe of the shipped default model (drow_detect/weights/default.pt): keys not given here take
# their defaults, which are config/train.yaml's (the paper's AdaDelta at a constant rate).
#
# Departure from the paper: Adam with a cosine decay instead of AdaDelta at a constant rate. In a
# paired pilot on the same data (1 thread each, epochs of 200 batches, constant rates), Adam reached
# in 4 epochs the validation loss AdaDelta reached in 7 (0.585); the previous shipped model's
# AdaDelta loss was still falling slowly after 8,000 batches. The cosine decay ends the run at a
# small rate instead of on a noisy step.

epochs: 80                        # 80 x 400 = 32,000 batches of 1024 windows
batches_per_epoch: 400
optimiser:
  name: adam
  lr: 1.0e-3
  schedule: cosine                # 1e-3 down to 1e-5 over the 32,000 batches
  final_lr_factor: 0.01
