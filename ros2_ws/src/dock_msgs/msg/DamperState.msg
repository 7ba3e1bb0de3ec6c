# What the MR dampers and the clutch/brake locks actually do.
# SI units and radians (REP 103). Every array has one entry per joint,
# in the order of joint_names (normally gyro_x, gyro_y, gyro_z, slide_z).

# Lock states.
uint8 LOCK_RELEASED=0
uint8 LOCK_ENGAGING=1
uint8 LOCK_ENGAGED=2
uint8 LOCK_SLIPPING=3

# stamp: simulated time of the state.
std_msgs/Header header

# Joint names: "gyro_x", "gyro_y", "gyro_z", "slide_z".
string[] joint_names

# Last commanded damping coefficient: [N*m*s/rad] for gyro joints, [N*s/m] for Slide-Z.
float64[] commanded_damping

# Damping coefficient actually reached (after the coil's response): same units.
float64[] damping

# MR damper coil current [A].
float64[] coil_current

# Damper effort: torque [N*m] for gyro joints, force [N] for Slide-Z.
float64[] effort

# Lock state of each joint's clutch/brake: one of the LOCK_* constants.
uint8[] lock_state

# Torque [N*m] (gyro clutches) or force [N] (Slide-Z brake) transmitted by the lock.
float64[] lock_effort

# Energy dissipated by all dampers and slipping locks [J], since the scenario started.
float64 dissipated_energy

# Part of dissipated_energy that the locks took (slipping and sticking) [J].
float64 lock_energy
