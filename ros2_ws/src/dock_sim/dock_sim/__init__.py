"""Kane-model simulation of the bionic soft-docking mechanism and its sim_node."""
