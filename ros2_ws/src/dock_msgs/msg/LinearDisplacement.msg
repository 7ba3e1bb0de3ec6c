# The Slide-Z linear displacement sensor.
# SI units (REP 103).

# stamp: simulated time of the sample.
# frame_id: the slide's child frame (sliding frame 2).
std_msgs/Header header

# Which joint: "slide_z".
string joint_name

# Raw sensor count; zero at the linear spring's rest length.
int64 counts

# Sensor resolution [m per count].
float64 resolution

# Slide displacement [m] = counts * resolution, plus noise when enabled.
float64 displacement
