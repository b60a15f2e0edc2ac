# What a controller saw and did for one Displacement sample: the loop's telemetry.
# header.stamp is the stamp of the Displacement sample this state answers.
std_msgs/Header header

# Which control law produced this: "pbsmc", "pid" or "open_loop".
string controller

float64 reference        # x_d at header.stamp, m
float64 measurement      # x (the displacement used), m
float64 error            # x_d - x, m
float64 output           # control output: actuation force command f, N
float64 voltage          # voltage command sent for this sample, V
float64 dt               # measured time since the previous sample, s
bool saturated           # the output bound or the voltage limits were active

# PBSMC internal terms (eqs. 1-13); zero for the other controllers.
float64 proxy_position           # x_p, m
float64 proxy_integral           # a = integral of (x_p - x), eq. (4), m s
float64 sliding_variable         # sigma = (x_d - x) + lambda (xdot_d - xdot), eq. (5), m
float64 proxy_sliding_variable   # sigma_1 = sigma - adot - lambda addot, eq. (6), m
float64 unsaturated_output       # f* before the bound F, N

# PID terms (eq. 3 for the plain PID); zero for the other controllers.
float64 p_term   # N
float64 i_term   # N
float64 d_term   # N

# Input health. A rejected input never yields a non-finite or out-of-range command.
uint8 INPUT_OK = 0
uint8 MEASUREMENT_REJECTED = 1   # non-finite or outside [measurement_min, measurement_max]
uint8 REFERENCE_REJECTED = 2     # non-finite or outside [reference_min, reference_max]
uint8 REFERENCE_MISSING = 4      # no reference covers this stamp (realtime mode holds the last)
uint8 OUTPUT_STOPPED = 8         # the sample said the amplifier's output was stopped: law not stepped
uint8 input_status               # bit set of the flags above
uint32 rejected_inputs           # inputs rejected since the controller started
