"""matplotlib set up in one place, and what every figure of a run shares.

:func:`pyplot` is the only place in the suite that picks the backend (Agg: files only, no
display needed); every figure module draws through it.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from dock_tools.analysis.run import Run

FloatArray = NDArray[np.float64]


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend (imported on first use)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig: Any, path: str | Path, dpi: int = 110) -> Path:
    """Write ``fig`` to ``path`` and close it."""
    path = Path(path)
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)
    return path


def time_label(run: Run) -> str:
    """The x-axis label of a run's time axis."""
    return f"time since {run.origin_label} [s]"


def lead(run: Run) -> float:
    """How much of the record before t = 0 the figures show [s]."""
    return 0.03 * max(run.end, 1e-3)


def crop(t: FloatArray, run: Run) -> NDArray[np.bool_]:
    """The samples a figure shows: from :func:`lead` before t = 0 on."""
    return t >= -lead(run)


def mark_scenarios(ax: Any, run: Run, label: bool) -> None:
    """A dash-dotted line at each scenario's load start."""
    for i, s in enumerate(run.scenarios):
        ax.axvline(
            s.time,
            color="tab:red",
            lw=0.8,
            alpha=0.5,
            ls="-.",
            label=f"{s.name} start" if label and i == 0 else None,
        )


def shade_gaps(ax: Any, run: Run, topic: str, label: bool) -> None:
    """Grey bands where ``topic`` has no messages (``find_gaps``)."""
    for i, (a, b) in enumerate(run.gaps.get(topic, [])):
        ax.axvspan(
            a,
            b,
            color="grey",
            alpha=0.12,
            lw=0,
            label="no data (messages lost)" if label and i == 0 else None,
        )


def legend_entries(axes: Iterable[Any]) -> tuple[list[Any], list[str]]:
    """The legend handles and labels of ``axes``, each label once, in order."""
    handles: list[Any] = []
    labels: list[str] = []
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    return handles, labels


def finish(fig: Any, path: str | Path, axes: Iterable[Any], ncol: int) -> Path:
    """One legend below the panels from the entries of ``axes``, then :func:`save`."""
    handles, labels = legend_entries(axes)
    if handles:
        fig.legend(
            handles, labels, loc="outside lower center", ncol=ncol, fontsize=9, frameon=False
        )
    return save(fig, path)


def draw_signal(
    ax: Any, t: FloatArray, y: FloatArray, *, max_cycles: int = 40, **style: Any
) -> None:
    """``ax.plot(t, y)``; for a signal with more than ``max_cycles`` oscillations over
    the plot (a 50 s Slide-Z record) the line is drawn thinner and its envelope, the
    lines through its local maxima and through its local minima, over it, so that the
    decay stays readable. Never a filled band: two filled series over each other are a
    solid block that hides the signal (and which series is which)."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    keep = np.isfinite(y)
    t, y = t[keep], y[keep]
    inner = np.arange(1, y.size - 1)
    top = inner[(y[inner] >= y[inner - 1]) & (y[inner] > y[inner + 1])]
    bottom = inner[(y[inner] <= y[inner - 1]) & (y[inner] < y[inner + 1])]
    if min(top.size, bottom.size) <= max_cycles:
        ax.plot(t, y, **style)
        return
    thin = {**style, "lw": 0.35 * float(style.get("lw", 1.0)), "alpha": 0.6}
    (line,) = ax.plot(t, y, **thin)
    label = style.get("label")
    envelope = {k: v for k, v in style.items() if k not in ("label", "alpha", "lw", "ls")}
    envelope.update(color=line.get_color(), lw=1.1, ls=style.get("ls", "-"))
    ax.plot(
        t[top],
        y[top],
        label=None if label is None else f"{label} (envelope of {top.size} oscillations)",
        **envelope,
    )
    ax.plot(t[bottom], y[bottom], **envelope)
    line.set_label(None)
