# The "e-stop" regime (dea_controller.experiments.regimes.ESTOP): the amplifier's output held at
# 0 V from 1.25 to 1.75 s of the run whatever the controller commands, the samples taken
# meanwhile flagged output_stopped (as the hardware driver flags those of a latched e-stop), so
# the controller rests its law and restarts it after the release. Record it with every law:
#   ros2 run dea_controller sweep --frequencies 1 --controllers pbsmc pid \
#     --params-file install/dea_plant_sim/share/dea_plant_sim/config/estop.yaml
plant_sim:
  ros__parameters:
    estop_start: 1.25
    estop_duration: 0.5
