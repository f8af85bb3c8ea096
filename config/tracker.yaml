# drow_track: multi-hypothesis Kalman tracker. Defaults equal drow_track.config.TrackerConfig().
# State x = [x, y, vx, vy] in the odom frame; times are seconds from the scan stamps.
motion:
  model: imm                    # "cv": constant velocity; "imm": IMM of constant velocity + near-stationary
  accel_noise: 1.0              # q: white-noise acceleration spectral density of CV (m^2/s^3), Q = q [[dt^3/3, dt^2/2], [dt^2/2, dt]] per axis
  measurement_std: 0.1          # sigma_r: detection position noise (m), R = sigma_r^2 I
  init_velocity_std: 1.0        # initial velocity standard deviation of a new track (m/s)
  stationary_position_noise: 0.01  # q_s: position random walk of the near-stationary model (m^2/s)
  stationary_velocity_std: 0.05    # velocity standard deviation kept by the near-stationary model (m/s)
  sojourn_cv_s: 4.0             # tau_cv: mean time in the CV model (s); switch prob 1 - exp(-dt/tau)
  sojourn_stationary_s: 4.0     # tau_st: mean time in the near-stationary model (s)
  init_stationary_prob: 0.5     # mu_st: IMM probability of the near-stationary model at birth
  max_dt: 2.0                   # dt is clipped to this (s) so a long gap cannot blow up P
association:
  gate_chi2: 9.21               # chi-square gate on d2 = y' S^-1 y (99 %, 2 dof); P_G = 1 - exp(-gate/2)
  gate_euclid: 1.0              # Euclidean cap on |z - Hx| (m)
  detection_prob: 0.9           # P_D
  occluded_detection_prob: 0.05 # P_D of a track hidden behind a nearer confirmed track (needs the sensor position)
  occluder_half_width: 0.35     # w: half-width of an occluding object (m); it hides bearings within asin(w / r)
  clutter_density: 0.02         # lambda_FA: false alarms per m^2 per scan
  birth_density: 0.005          # lambda_B: new objects per m^2 per scan; new track score ln(lambda_B / lambda_FA)
  min_detection_score: 0.25     # detections with a lower detector score are ignored (tuned on the simulator's validation logs: MOTA 0.02 -> 0.44, tracked AP +0.013; 0.4 loses AP)
  score_llr_weight: 0.0         # w_s: each hit's track score also gains w_s * clip(logit(score) - logit(prior), +-clip) (lifecycle.score_evidence_prior/clip): a detection is evidence in proportion to its score
  class_llr_weight: 0.0         # w_c: each hit's track score also gains w_c * ln(sum_c p(c) l(c) / mean_c l(c)), p the track's class belief, l the detection's class probabilities: a detection of the class the track believes in is likelier its own (drow_track/scoring.py, class_llr); like score_llr_weight it also enters the reported confidence's evidence, which the calibration was not fitted with
  k_best: 4                     # k: Murty assignments per parent hypothesis (1 = global nearest neighbour)
  max_hypotheses: 8             # cap on global hypotheses per cluster
  prune_log_ratio: 7.0          # drop hypotheses whose score is this far below the cluster's best
  n_scan: 3                     # N: decisions older than N scans are fixed to the best hypothesis
  max_gate_detections: 8        # a hypothesis gates at most its this many nearest detections (bounds the pairs in clutter; the others may still start tracks)
  max_cluster_tracks: 16        # a cluster with more tracks than this ...
  max_cluster_detections: 32    # ... or more detections takes one best assignment (GNN) instead of Murty's k best; counted in Tracker.degraded_clusters
  max_murty_tracks: 256         # per scan, tracks in clusters solved by Murty (smallest clusters first); the clusters beyond it take GNN too
lifecycle:
  confirm_mode: score           # "score": confirm at score >= confirm_score; "m_of_n": confirm_m hits in the last confirm_n scans
  confirm_score: 6.0            # LLR confirmation threshold
  confirm_m: 3                  # M of M-of-N confirmation
  confirm_n: 4                  # N of M-of-N confirmation
  confirm_detection_score: null # a hit by a detection scored at least this confirms the track at once, its birth too, unless a confirmed track gates it (null: off; 0.95 measured: real Leigh 7 tracked AP +0.007, but ID switches 99 -> 113 on simulated seeds 11-14; a Detection without a score has 1.0)
  warmup_s: 0.5                 # start-up: this long (s) after the first scan or a step longer than warmup_gap_s, a detection scored >= warmup_confirm_score confirms at once as above (null: off; measured: README)
  warmup_gap_s: 1.0             # a step longer than this (s) restarts the warm-up (the scans had stopped; a surviving confirmed track still gates its object)
  warmup_confirm_score: 0.5
  score_cap: 12.0               # existence evidence E <= score_cap (the LLR and the scores' log-odds added), capped so that coasting lowers it quickly
  score_evidence_weight: 1.0    # reported confidence only: each hit also adds w * clip(logit(score) - logit(prior), +-clip) of its detection's score (0: off)
  score_evidence_prior: 0.5     # the score a detection of no evidence either way has
  score_evidence_clip: 4.0      # largest log-odds one detection's score adds or takes
  score_evidence_survival_per_s: 0.5  # reported confidence only: the existence survives each second with this probability (IPDA's p_S; a step of dt s keeps p ** dt, so one laser or several, at any rate, decay alike; 1: never decays)
  tentative_score_drop: 4.0     # delete a tentative track when its score falls this far below its maximum
  confirmed_score_drop: 60.0    # the same for confirmed tracks
  coast_young_s: 0.6            # delete a confirmed track unseen for this long (s) ...
  coast_mature_s: 2.0           # ... or this long once it has mature_hits hits
  coast_tentative_s: 0.25       # delete a tentative track unseen for this long (s): ~3 scan periods of scan_period_s, the 2 misses that drop its score by tentative_score_drop plus one lost scan; a slower laser (the slowest measured period) stretches it to as many of its scans. All coast times apply before prediction too, so no gap revives a track
  scan_period_s: 0.077          # nominal scan period (s; the S300's 13 Hz) until the lasers' are measured from their stamps (drow_track/periods.py): a gap of k periods between scans counts k - 1 misses (misses, age; not the score; the fastest laser's period), the confidence's h lasts 0.75 of a period (the slowest laser's)
  mature_hits: 15               # hits after which a track counts as mature: it coasts longer and also gates on each IMM model
  max_position_std: 1.5         # delete when sqrt of the largest position-covariance eigenvalue exceeds this (m)
classes:
  names: [wheelchair, walker, person]  # the class set, by name
  prob_floor: 0.02              # class likelihoods are floored at this (and omitted classes take it)
  forgetting: 0.02              # each update mixes this much of the uniform distribution into the posterior
confidence:                     # what a published track's confidence is
  # sigmoid(a E + b h + c h logit(s) + d): E the existence evidence (lifecycle.score_*), h 1 when the
  # track took a detection less than 0.75 of the slowest laser's measured scan period ago (scan_period_s until
  # measured), s that detection's score; a
  # probability that the track is a real object now. Fitted by `drow-eval calibrate-tracks` on the simulator's validation logs (seeds
  # 21, 22) and the real tuning file (README); null: sigmoid(E), which ranks but is not calibrated
  calibration: [0.105853, 1.5603, 0.0, 1.230345]
