"""Figures in the paper's style (joint displacements as Figs. 11 to 14 and 16).

Data in SI; the axes show the paper's units (deg, mm) through :mod:`dock_sim.units`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dock_sim.parameters import CONTROL_AMPLITUDE, LIMITED_AMPLITUDE
from dock_sim.units import displacement_to_paper

TITLES = ("Gyro-X joint (x4)", "Gyro-Y joint (x5)", "Gyro-Z joint (x6)", "Slide-Z joint (x10)")
UNITS = ("deg", "deg", "deg", "mm")


def plot_joints(
    path: str | Path,
    series: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
    title: str,
) -> Path:
    """Four panels of joint displacement against time.

    Args:
        path: PNG file to write.
        series: label → (t (S,) [s], joints (S, 4) [rad ×3, m]).
        title: figure title.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 7), sharex=True, constrained_layout=True)
    control = displacement_to_paper(CONTROL_AMPLITUDE)
    limited = displacement_to_paper(LIMITED_AMPLITUDE)
    for j, ax in enumerate(axes.flat):
        for i, (label, (t, joints)) in enumerate(series.items()):
            style = {"lw": 2.2, "alpha": 0.55} if i == 0 else {"lw": 0.9, "ls": "--"}
            ax.plot(t, displacement_to_paper(joints)[:, j], label=label, **style)
        for level, style, name in ((control[j], ":", "control amplitude"),
                                   (limited[j], "--", "limited amplitude")):
            ax.axhline(level, color="grey", ls=style, lw=0.8, label=f"±{name} (Table 1)")
            ax.axhline(-level, color="grey", ls=style, lw=0.8)
        ax.set_title(TITLES[j])
        ax.set_ylabel(f"displacement [{UNITS[j]}]")
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("time [s]")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    fig.suptitle(title)
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
