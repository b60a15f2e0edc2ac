# One sample of the desired trajectory x_d(t) and its derivatives (paper eq. A.4-A.6).
# header.stamp is the time at which the trajectory should have this value.
std_msgs/Header header

float64 position      # m
float64 velocity      # m/s
float64 acceleration  # m/s^2
