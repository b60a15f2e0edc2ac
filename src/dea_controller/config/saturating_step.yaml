# The "saturating step" regime (dea_controller.experiments.regimes): a 0.3 mm step from rest at
# 0 s, near the stroke at 4 kV, so the amplifier saturates on the way up. Record it with every law
# (overshoot, 2 % settling):
#   ros2 run dea_controller sweep --waveform step --controllers pbsmc pid \
#     --params-file install/dea_controller/share/dea_controller/config/saturating_step.yaml
reference_generator:
  ros__parameters:
    amplitude: 0.0003
    offset: 0.0
    step_time: 0.0
