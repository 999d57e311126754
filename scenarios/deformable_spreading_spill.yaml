# The free-camera study on the growing, drifting "oil spill" target.
#   python examples/track_deformable_target.py --scenario scenarios/deformable_spreading_spill.yaml
duration: 25.0
target_preset: spreading_spill
desired_area: 0.5
initial_pose: [3.0, -2.0, 10.0, 0.0, 0.0, -0.3]
