"""Figures in the paper's style (pure: matplotlib only, no rclpy; data in SI, axes in the
paper's units through :mod:`dock_common.units`).

* :mod:`.common`: matplotlib set up once (:func:`~.common.pyplot`, the Agg backend) and the
  pieces every run figure shares (time axis, scenario marks, gaps, legend, saving);
* :mod:`.joints`: joint displacements against Table 1 (Figs. 11 to 14, 16, 21; ``dock report``
  and ``dock demo``); :mod:`.base`: base velocity (Fig. 20); :mod:`.contact`: contact wrench
  (Fig. 19); :mod:`.dampers`: MR dampers and clutch/brake locks;
* :mod:`.study`: the PSO study's Figs. 9 to 14; :mod:`.tradeoff`: ``dock evaluate --sweep``.
"""
