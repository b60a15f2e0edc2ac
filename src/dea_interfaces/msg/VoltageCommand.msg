# The voltage the controller asks the high-voltage amplifier to put across the DEA.
# header.stamp is the stamp of the Displacement sample this command answers.
std_msgs/Header header

# Actuator voltage, volts (not the amplifier's low-voltage input).
float64 voltage
