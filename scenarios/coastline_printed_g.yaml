# The coastline study with the NMPC predicting with row 3 of g exactly as
# printed in the paper (see DESIGN.md), to study the effect of the error.
mpc:
  g_form: paper
