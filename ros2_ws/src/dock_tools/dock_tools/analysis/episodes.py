"""Contact episodes: how long the load/contact wrench on segment 5 is non-zero (pure numpy)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from dock_sim.signals import GAP_FACTOR, nominal_period

#: |component| above this [N, N·m] counts as a non-zero load/contact wrench.
CONTACT_THRESHOLD = 1e-9


@dataclass(frozen=True)
class Episode:
    """One contact episode: consecutive samples with a non-zero wrench.

    ``start``/``end`` bound the time the samples cover [s]; ``impulse`` is Σ wrench·Δt
    (6,) [N·s ×3, N·m·s ×3]; the peaks are of |F| [N] and |M| [N·m].
    """

    start: float
    end: float
    samples: int
    peak_force: float
    peak_torque: float
    impulse: tuple[float, float, float, float, float, float]

    @property
    def duration(self) -> float:
        return self.end - self.start


def contact_episodes(
    t: ArrayLike,
    wrench: ArrayLike,
    threshold: float = CONTACT_THRESHOLD,
    period: float | None = None,
) -> list[Episode]:
    """The episodes in which the load/contact wrench is non-zero.

    A sample is *in contact* if any of its components has |w| > ``threshold``. Each
    sample stands for the interval that ends at its stamp, ``min(t_i − t_{i−1}, period)``
    long (sim_node publishes the load averaged over the step that ends at the stamp;
    the cap keeps a message lost just before a contact from stretching it), so k
    consecutive contact samples at spacing dt last k·dt. Contact samples with no zero
    sample between them form one episode, unless more than :data:`GAP_FACTOR` periods
    pass without a message (a lost message or two inside a contact does not split it);
    an episode lasts from the start of its first sample's interval to its last stamp.

    Args:
        t: (N,) sample times [s], increasing.
        wrench: (N, 6) force [N] and torque [N·m] (or (N, k) of any components).
        threshold: the largest |component| still counted as zero.
        period: the nominal sample period [s]; default the median spacing of ``t``.
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    if t.size == 0:
        return []
    w = np.asarray(wrench, dtype=float).reshape(t.size, -1)
    dt_nominal = nominal_period(t) if period is None else float(period)
    gaps = np.diff(t, prepend=t[0] - dt_nominal)
    cover = np.minimum(gaps, dt_nominal) if dt_nominal > 0 else gaps
    active = np.any(np.abs(np.nan_to_num(w)) > threshold, axis=1)
    episodes: list[Episode] = []
    i, n = 0, t.size
    while i < n:
        if not active[i]:
            i += 1
            continue
        j = i
        while (
            j + 1 < n
            and active[j + 1]
            and (dt_nominal <= 0 or gaps[j + 1] <= GAP_FACTOR * dt_nominal)
        ):
            j += 1
        seg = slice(i, j + 1)
        ws, dts = w[seg], cover[seg]
        force = np.linalg.norm(ws[:, :3], axis=1) if ws.shape[1] >= 3 else np.abs(ws).max(axis=1)
        torque = np.linalg.norm(ws[:, 3:6], axis=1) if ws.shape[1] >= 6 else np.zeros(len(dts))
        impulse = np.zeros(6)
        k = min(6, ws.shape[1])
        impulse[:k] = (ws[:, :k] * dts[:, None]).sum(axis=0)
        episodes.append(
            Episode(
                start=float(t[i] - cover[i]),
                end=float(t[j]),
                samples=j - i + 1,
                peak_force=float(force.max()),
                peak_torque=float(torque.max()),
                impulse=tuple(float(v) for v in impulse),  # type: ignore[arg-type]
            )
        )
        i = j + 1
    return episodes


def contact_summary(episodes: Sequence[Episode]) -> dict[str, Any]:
    """Total contact time, number of episodes and first-to-last span of ``episodes`` [s]."""
    if not episodes:
        return {
            "present": False,
            "total_duration_s": 0.0,
            "episodes": 0,
            "first_start_s": None,
            "last_end_s": None,
            "span_s": 0.0,
        }
    return {
        "present": True,
        "total_duration_s": float(sum(e.duration for e in episodes)),
        "episodes": len(episodes),
        "first_start_s": episodes[0].start,
        "last_end_s": episodes[-1].end,
        "span_s": episodes[-1].end - episodes[0].start,
    }
