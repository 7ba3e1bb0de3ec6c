"""Analysis of a recorded run (pure numpy, no rclpy): ``dock report`` and ``dock evaluate``.

* :mod:`.labels`: the names and paper units a report shows;
* :mod:`.signals`: peaks, settling (the one definition, :mod:`dock_sim.response_times`),
  sample gaps, the odometry rotation, clutch/brake lock events;
* :mod:`.episodes`: contact episodes of the load/contact wrench;
* :mod:`.run`: a run as SI arrays on one time axis (:class:`~.run.Run`) and its warnings;
* :mod:`.summary`: the JSON-ready summary; :mod:`.markdown`: the same as a Markdown page.

The bag side (decoding, choosing topics and the time axis) is :mod:`dock_tools.run_reader`;
the figures are :mod:`dock_tools.figures`.
"""
