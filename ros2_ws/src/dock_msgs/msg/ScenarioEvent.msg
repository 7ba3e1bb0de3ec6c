# Announces a collision scenario that started or finished on sim_node.
# SI units and radians (REP 103).

# stamp: simulated time of the event. frame_id: the inertial frame.
std_msgs/Header header

# Scenario name: "pulse_6d" | "unidirectional" | "custom" | "docking".
string scenario

# External force [N], inertial frame, acting at the tip of segment 5.
geometry_msgs/Vector3 force

# External torque [N*m], inertial frame, acting on segment 5.
geometry_msgs/Vector3 torque

# Simulated time at which the load starts [s].
float64 start_time

# Duration of the load [s].
float64 duration
