"""MR damper and clutch/brake control (controller_node), PSO stiffness optimisation
(optimizer_node)."""
