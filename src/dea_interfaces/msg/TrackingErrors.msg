# The paper's eq. (17) live, one message per whole period of the reference (tracking_monitor).
# header.stamp: the end of the period, on the stamps' clock (the samples' time base).
std_msgs/Header header

uint32 period_index      # k: the period [k T, (k+1) T) of trajectory time (0: the reference's first sample)
float64 period           # T, s
float64 period_e_m       # e_m over this period alone, % of its reference's range
float64 period_e_rms     # e_rms over this period alone, %
uint32 period_samples    # displacement samples in it

# Over the whole periods after the first (the window ros2 run dea_controller metrics measures)
# so far: at the run's end, the figures metrics gives for its bag. NaN until the window begins.
float64 e_m              # %
float64 e_rms            # %
uint32 samples
