# One rotary encoder of a gyro joint (Gyro-X, Gyro-Y or Gyro-Z).
# SI units and radians (REP 103).

# stamp: simulated time of the sample.
# frame_id: the joint's child frame (the frame the joint turns).
std_msgs/Header header

# Which joint: "gyro_x" | "gyro_y" | "gyro_z".
string joint_name

# Raw encoder count; zero at the torsion spring's rest angle.
int64 counts

# Counts per full revolution of the joint (resolution = 2*pi/counts_per_revolution rad).
uint32 counts_per_revolution

# Joint angle [rad] = counts * 2*pi / counts_per_revolution, plus noise when enabled.
float64 angle
