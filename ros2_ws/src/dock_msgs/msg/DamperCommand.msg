# Commands to the four magnetorheological (MR) dampers and the clutch/brake locks.
# SI units and radians (REP 103). Order of every array:
#   [0] Gyro-X, [1] Gyro-Y, [2] Gyro-Z, [3] Slide-Z.

# stamp: time the command was computed.
std_msgs/Header header

# Commanded damping coefficients: Gyro-X, Gyro-Y, Gyro-Z [N*m*s/rad], Slide-Z [N*s/m].
# Exactly 4 finite, non-negative values; the receiver refuses anything else.
float64[] damping

# Locks, same order: electromagnetic clutches of Gyro-X/Y/Z, brake slide of Slide-Z.
# true = engage, false = release.
# Empty = leave the locks as they are; otherwise exactly 4 values.
bool[] lock

# Stamp of the sensor sample this command answers (the newest joint sample it was
# computed from); zero when it answers none (e.g. the fail-safe command). A sim_node
# in step_mode lockstep advances once the command for its current stamp has arrived.
builtin_interfaces/Time sensor_stamp
