# One displacement sample of the actuator's output (the baffle's position).
# header.stamp is the time the sample was taken; header.frame_id names the sensor.
std_msgs/Header header

# Position along the actuation axis, metres (REP 103). Positive = extension under voltage.
float64 position

# The amplifier's output was latched at its safe 0 V when this sample was taken (an emergency
# stop, a latched fault): the commands answering it are not applied, so the controllers do not
# step their law on it and restart it at the first sample after the release. False from a
# source that cannot tell (the default).
bool output_stopped
