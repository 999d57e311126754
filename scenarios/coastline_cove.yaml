# The coastline study over a hand-drawn shoreline instead of the generated
# one: scenarios/shorelines/cove.csv, 35 points 15 m apart over 510 m,
# a straight beach, a cove curving 40 degrees inland, a headland turning
# 75 degrees seaward and a second bay. The land is on the left of the
# points' order, so the sea is on the right of the drone and of the image;
# the waves and the tide are the generated coast's defaults, applied along
# the shore's local normals. The controller keeps its defaults.
#   python examples/track_coastline.py --scenario scenarios/coastline_cove.yaml
duration: 60.0
coastline:
  shoreline_file: shorelines/cove.csv
