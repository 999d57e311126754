# The coastline study with the paper's own NMPC: the authors' weights
# summed per prediction step, the kinematic camera model (no autopilot
# lag), no recovery from an infeasible start, the paper's raw target-motion
# estimate (eq. velocity_errors_ekf), its tan(a) error and its polygon: the
# window-cut sea region resampled as a whole, every vertex taken for a
# material point.
#   python examples/track_coastline.py --scenario scenarios/coastline_authors.yaml
mpc:
  Q: [650.0, 650.0, 1.0, 180.0]
  P: [650.0, 650.0, 1.0, 180.0]
  R: [5.0, 10.0, 300.0, 5.0]
  weighting: per_step
  actuation_time_constant: 0.0
  recovery: false
  angle_error: tangent
extractor:
  window_polygon: false
  target_motion:
    estimator: raw
