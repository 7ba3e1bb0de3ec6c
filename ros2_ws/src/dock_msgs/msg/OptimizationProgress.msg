# Published by optimizer_node once per particle swarm optimisation (PSO) iteration
# (paper Section 4). SI units and radians (REP 103).

# stamp: wall-clock time of the report.
std_msgs/Header header

# Iteration just finished (1-based) and the iteration limit.
uint32 iteration
uint32 max_iterations

# Simulations run so far (all particles, all iterations).
uint32 simulations

# Best fitness so far, F_g of eq. (21) (dimensionless; F_g < 1 meets the criterion).
float64 best_fitness

# Stiffness of the best particle: Gyro-X, Gyro-Y, Gyro-Z [N*m/rad], Slide-Z [N/m].
float64[] best_stiffness

# Fraction of the swarm in this iteration that met every amplitude limit (0..1).
float64 feasible_fraction
