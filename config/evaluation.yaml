# Evaluation protocol (evaluation/, `drow-eval`). Defaults equal evaluation.config.EvaluationConfig.
# Units: metres, seconds.

radii: [0.1, 0.3, 0.5, 0.7, 0.9]   # R: match radii; a detection matches a centre at most R away
headline_radius: 0.5               # the radius of the headline numbers and of the main figures
classes: [wheelchair, walker, person]  # evaluated classes (those annotated on every frame are kept)
per_class: all                     # per-class candidates: all = every detection scored by its p(class)
                                   # (the DROW paper's public evaluation); argmax = only detections
                                   # whose most probable class it is
distance:                          # precision/recall against the distance from the laser
  bin_m: 1.0                       # width of a distance bin
  max_m: 15.0                      # last bin edge; farther objects count in the last bin
  threshold: null                  # t: score threshold; null = each curve's own peak-F1 threshold
stamp_tolerance_s: 0.001           # detection lines join annotated scans by stamp within this (s)
detector_batch_scans: 64           # scans per detector call with --model
