# The coastline study with IPOPT (the reference solver) in the loop; its
# solve time cap is raised above the 50 ms control period, so this runs
# slower than real time.
mpc:
  solver: ipopt
  max_solve_time: 0.5
