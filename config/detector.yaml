# DROW detector configuration (drow_detect.config.DetectorConfig; these values are its defaults).
# Paper symbols: l, n, H (cutout); T, w_c, sigma (voting).

# Detected classes, in network output order after the background logit.
# The paper's model is [wheelchair, walker]; names from: wheelchair, walker, person.
classes: [wheelchair, walker, person]

cutout:
  window_width: 1.66        # l: real-world window width (m) around each beam; half angle atan(0.5 l / r)
  n_samples: 48             # n: evenly spaced samples per window
  depth_clamp: 1.0          # H: values clamped to [r - H, r + H] (m), then (x - r) / H in [-1, 1]
  padding_depth: 29.99      # depth (m) for no-return beams (0, NaN, inf, out of range) and outside the FOV
  resampling: linear        # linear: interpolate beams; area: average beams per sample bin when the window spans more beams than samples
  centre: true              # ablation: subtract the centre depth r
  clamp: true               # ablation: clamp to [r - H, r + H]
  fixed_angular_window: false  # ablation: no resampling, the n beams around the beam
  raw: false                # ablation: raw depths in metres (no clamp, centring or division by H)

temporal:                   # not in the seed paper (its follow-up, DR-SPAAM's DROW3): past scans as input channels
  scans: 1                  # scans per input, the current one included; 1 = the paper's single-scan DROW
  stride: 1                 # every stride-th earlier scan
  laser_mount: [0.0, 0.0, 0.0]  # laser (x, y, yaw rad) in the odometry's base frame: base poses -> laser poses
  max_gap_s: 1.0            # a scan more than this older than the next one breaks the history
  max_jump_m: 1.0           # odometry moving more than this between consecutive scans breaks the history
  max_turn_deg: 45.0        # odometry turning more than this between consecutive scans breaks the history

network:
  architecture: cnn         # cnn: the paper's network; mlp: fully connected layers instead (ablation)
  dropout: 0.25             # dropout after each hidden layer (training only)
  batch_norm_eps: 1.0e-5    # batch-norm epsilon
  mlp_hidden: [256, 256]    # hidden widths of the MLP (architecture: mlp only)
  offsets: shared           # shared: one (dx, dy) per window (the paper); per_class: one per class, each class votes at its own centre

labels:
  radius:                   # a window takes the class of the closest annotated centre within this radius (m)
    wheelchair: 0.6
    walker: 0.75            # the paper: 0.4. Returns on a simulated walker (tubes and its user's legs) lie
                            # 0.47 m (median) to 0.69 m (99th percentile) from the frame centre: 0.4 m labels
                            # 5 % of them, 0.6 m leaves the legs (17 %) as background, 0.75 m covers them
    person: 0.35

voting:
  threshold: 0.5            # T: a window votes when 1 - p(background) > T
  class_weights:            # w_c: class votes weigh w_c p(c) / sum_i w_i p(i) (paper: bg 0.38, wheelchair 0.60, walker 0.49)
    background: 0.38
    wheelchair: 0.60
    walker: 0.49
    person: 0.49            # not in the paper: untuned, to be tuned on the validation split
  cell_size: 0.1            # grid cell size (m)
  blur_sigma: 2.93          # sigma: Gaussian blur of the vote grids (cells)
  blur_truncate: 4.0        # blur kernel radius = round(truncate * sigma) cells
  nms_size: 3               # side (cells) of the neighbourhood a local maximum must dominate
  min_peak: 0.5             # least blurred agnostic value to detect, in votes (a lone vote of weight 1 peaks at 1)
  score_scale: 5.0          # score = 1 - exp(-v / score_scale), v = blurred agnostic value in votes
  skip_no_return: true      # windows centred on a no-return beam are not run and never vote
  refine_peaks: true        # not in the paper: detections at the sub-cell peak (Gaussian fit along each axis), not the cell centre
  reference_increment_deg: 0.5  # not in the paper: votes weigh |increment| / this (same evidence at any resolution); 0 = weight 1

calibration:                # not in the paper: scores as probabilities (drow-eval calibrate fits these)
  coefficients: {}          # per class [a, b, c]: score = sigmoid(a logit(s) + b log(p_class) + c); {} = uncalibrated (the voting score s)
  thresholds: {}            # per class: operating threshold of published detections (peak-F1 on the tuning data); {} = none
  fitted_on: []             # the data they were fitted on (provenance)

inference:
  fast: true                # folded batch-norm, frozen channels-last GEMM network (same results within float tolerance)
  num_threads: 0            # torch intra-op threads set by the Detector; 0 keeps torch's setting
  max_batch_windows: 8192   # windows per network call
  max_beams: 8192           # scans with more beams are refused (bounded time per scan)
