# The coastline study in a steady onshore breeze, flying faster, with
# stronger waves. Load with:
#   python examples/track_coastline.py --scenario scenarios/coastline_windy.yaml
duration: 30.0
seed: 7
forward_speed: 2.5
# 2.9 N is 20 % of the Iris's weight, blowing from the sea.
wind_W: [0.0, -2.9, 0.0]
coastline:
  waves:
  - amplitude: 2.0
    wavelength: 60.0
    period: 10.0
    direction: 0.3
  - amplitude: 0.8
    wavelength: 20.0
    period: 6.0
    direction: -0.6
