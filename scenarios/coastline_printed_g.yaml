# The coastline study with the NMPC predicting with row 3 of g exactly as
# printed in the paper (see docs/design.md), to study the effect of the error.
mpc:
  g_form: paper
