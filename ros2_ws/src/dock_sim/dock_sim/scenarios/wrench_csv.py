"""Scenario ``wrench_csv``: a wrench time series read from a CSV file (SI units).

The file (``file``) has a header line naming the seven columns and one row per sample::

    t, Fx, Fy, Fz, Mx, My, Mz
    0.000, 0, 0, 0, 0, 0, 0
    0.002, 80, 0, -40, 0, 5, 0
    0.010, 0, 0, 0, 0, 0, 0

t [s] from the load's beginning (``start`` s after the scenario start; t >= 0, strictly
increasing), the force at the tip of segment 5 [N] and the torque on segment 5 [N·m],
inertial frame. Between two samples the wrench is linear, before the first and after
the last it is zero (dock_sim.loads.LoadSchedule). Limits as for a pulse: every
component within 10 kN / 10 kN·m, the series at most 1 h and at most
:data:`MAX_ROWS` samples. A bad file is refused naming ``file``, the line and the
problem.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from dock_sim.limits import MAX_FORCE, MAX_PULSE_DURATION, MAX_TORQUE
from dock_sim.loads import LoadSchedule
from dock_sim.scenarios.pulse import start_of
from dock_sim.scenarios.registry import (
    Scenario,
    ScenarioError,
    ScenarioRequest,
    ScenarioSpec,
    register,
)

COLUMNS = ("t", "fx", "fy", "fz", "mx", "my", "mz")
MAX_ROWS = 1_000_000


def read_wrench_csv(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(t (N,), wrench (N, 6)) of a wrench CSV file, checked; ScenarioError naming
    ``file`` otherwise."""
    where = f"file: {path}"
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
    except (OSError, UnicodeDecodeError) as err:
        raise ScenarioError(f"{where}: cannot read it ({err})") from None
    except csv.Error as err:
        raise ScenarioError(f"{where}: not a CSV file ({err})") from None
    if not rows or [c.strip().lower() for c in rows[0]] != list(COLUMNS):
        raise ScenarioError(f"{where}: the first line must be the header t,Fx,Fy,Fz,Mx,My,Mz")
    body = rows[1:]
    if len(body) < 2:
        raise ScenarioError(f"{where}: needs at least 2 samples, got {len(body)}")
    if len(body) > MAX_ROWS:
        raise ScenarioError(f"{where}: at most {MAX_ROWS} samples, got {len(body)}")
    data = np.empty((len(body), 7))
    for i, r in enumerate(body):
        if len(r) != 7:
            raise ScenarioError(f"{where}: line {i + 2}: expected 7 values, got {len(r)}")
        try:
            data[i] = [float(c) for c in r]
        except ValueError:
            raise ScenarioError(f"{where}: line {i + 2}: not a number in {r}") from None
        if not all(math.isfinite(v) for v in data[i]):
            raise ScenarioError(f"{where}: line {i + 2}: values must be finite, got {r}")
    t, w = data[:, 0], data[:, 1:]
    if t[0] < 0.0:
        raise ScenarioError(f"{where}: line 2: t must be >= 0, got {t[0]:g}")
    bad = np.nonzero(np.diff(t) <= 0.0)[0]
    if bad.size:
        raise ScenarioError(f"{where}: line {int(bad[0]) + 3}: t must increase")
    if t[-1] > MAX_PULSE_DURATION:
        raise ScenarioError(f"{where}: the series must end within {MAX_PULSE_DURATION:g} s")
    for cols, limit, unit in ((slice(0, 3), MAX_FORCE, "N"), (slice(3, 6), MAX_TORQUE, "N*m")):
        over = np.nonzero(np.any(np.abs(w[:, cols]) > limit, axis=1))[0]
        if over.size:
            raise ScenarioError(
                f"{where}: line {int(over[0]) + 2}: each component within +-{limit:g} {unit}"
            )
    return t, w


def _wrench_csv(request: ScenarioRequest) -> ScenarioSpec:
    if not request.file:
        raise ScenarioError("file: scenario 'wrench_csv' needs the path of a CSV file")
    start = start_of(request)
    t, w = read_wrench_csv(request.file)
    load = LoadSchedule(t[:-1], t[1:], w[:-1], w[1:])
    zero = (0.0, 0.0, 0.0)
    return ScenarioSpec(
        "wrench_csv",
        zero,
        zero,
        float(t[-1]),
        start=start,
        wrench=load,
        source=str(request.file),
    )


WRENCH_CSV = register(
    Scenario(
        "wrench_csv",
        "a wrench time series from a CSV file (t, Fx..Mz; SI), linear between samples",
        ("file", "start"),
        _wrench_csv,
    )
)
