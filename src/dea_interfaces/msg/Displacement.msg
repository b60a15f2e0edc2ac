# One displacement sample of the actuator's output (the baffle's position).
# header.stamp is the time the sample was taken; header.frame_id names the sensor.
std_msgs/Header header

# Position along the actuation axis, metres (REP 103). Positive = extension under voltage.
float64 position
