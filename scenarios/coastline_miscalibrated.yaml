# The coastline study with a camera calibrated 5 % long in focal length
# and 6 px off in its principal point: the extractor, the recorder and the
# NMPC's barrier believe these intrinsics, the camera renders with its own.
#   python examples/track_coastline.py --scenario scenarios/coastline_miscalibrated.yaml
faults:
  calibration:
    focal_scale: [1.05, 1.05]
    principal_point_offset: [6.0, 0.0]
