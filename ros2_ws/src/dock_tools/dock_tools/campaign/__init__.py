"""Monte Carlo capture campaigns (``dock campaign``): no rclpy, no ROS graph.

* :mod:`.config`: the YAML config, checked whole before any case runs, and the seeded
  draw of one case's inputs from (seed, case id);
* :mod:`.cases`: one case through the existing offline simulation (dock_sim.docking_experiment,
  dock_sim.simulation) and the success criteria with their margins;
* :mod:`.store`: the append-only, fsync'd per-case results and the final table;
* :mod:`.engines`: a local process pool or a Dask distributed cluster;
* :mod:`.report`: summary (Wilson interval), worst cases, envelope plots.
"""
