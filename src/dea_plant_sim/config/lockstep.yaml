# Parameters for a deterministic lockstep run: pass this file to every node of the run,
#   ros2 run dea_plant_sim plant_sim --ros-args --params-file <this file>
#   ros2 run dea_controller reference_generator --ros-args --params-file <this file>
#   ros2 run dea_controller pbsmc_controller --ros-args --params-file <this file>
# The plant owns sim time (it publishes /clock); every other node follows it.
/**:
  ros__parameters:
    use_sim_time: true

plant_sim:
  ros__parameters:
    mode: lockstep
    sample_rate: 1000.0
