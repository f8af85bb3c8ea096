# The recipe of the shipped temporal model (drow_detect/weights/temporal.pt): the single-scan
# model's recipe (config/train_default_model.yaml: Adam, cosine decay) on five-scan inputs with
# per-class offsets (config/detector_temporal.yaml), windows held as float16 (five times the
# windows of a single-scan model: 4 GB instead of 8 GB for the training split).

detector_config: config/detector_temporal.yaml
epochs: 50                        # 50 x 400 = 20,000 batches of 1024 windows (the single-scan model: 32,000)
batches_per_epoch: 400
window_dtype: float16
optimiser:
  name: adam
  lr: 1.0e-3
  schedule: cosine                # 1e-3 down to 1e-5 over the 20,000 batches
  final_lr_factor: 0.01
