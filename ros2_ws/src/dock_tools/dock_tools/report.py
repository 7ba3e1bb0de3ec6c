"""The report of one recorded run (the core of ``dock report BAG``): figures and summaries.

:func:`make_report` reads the bag (:func:`dock_tools.run_reader.read_run`), summarises it
(:mod:`dock_tools.analysis.summary`, :mod:`dock_tools.analysis.markdown`) and writes every
entry of :data:`OUTPUTS` (the figures of :mod:`dock_tools.figures`), then summary.md and
summary.json. Units: SI inside (docs/design.md); the paper's units only on the figures and in the
summary.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dock_sim.response_times import SETTLING_FRACTION, SETTLING_HOLD_S
from dock_tools.analysis.episodes import CONTACT_THRESHOLD
from dock_tools.analysis.markdown import summary_markdown
from dock_tools.analysis.run import ReportError, Run
from dock_tools.analysis.summary import jsonable, summarize
from dock_tools.animation import DEFAULT_MAX_FRAMES

__all__ = [
    "CONTACT_THRESHOLD",
    "FigureOptions",
    "OUTPUTS",
    "SETTLING_FRACTION",
    "SETTLING_HOLD_S",
    "ReportError",
    "ReportFiles",
    "default_output",
    "make_report",
]


@dataclass(frozen=True)
class FigureOptions:
    """What the outputs of a report may cost: ``animation`` False skips animation.gif
    (the slowest output: about 0.1 s a frame on this machine), ``max_frames`` bounds its
    frames (a longer run is sampled more sparsely; None: every 1/15 s)."""

    animation: bool = True
    max_frames: int | None = DEFAULT_MAX_FRAMES


#: An output of a report: (run, its summary, the output folder, options) → the file
#: written, or None when the run has nothing to show for it (or the options skip it).
OutputWriter = Callable[[Run, dict[str, Any], Path, FigureOptions], "Path | None"]


def _joints(run: Run, summary: dict[str, Any], out: Path, opt: FigureOptions) -> Path | None:
    from dock_tools.figures.joints import plot_joints_report

    return plot_joints_report(out / "joints.png", run, summary)


def _base(run: Run, summary: dict[str, Any], out: Path, opt: FigureOptions) -> Path | None:
    from dock_tools.figures.base import plot_base_velocity

    return plot_base_velocity(out / "base_velocity.png", run)


def _contact(run: Run, summary: dict[str, Any], out: Path, opt: FigureOptions) -> Path | None:
    from dock_tools.figures.contact import plot_contact

    threshold = (summary["contact"] or {}).get("threshold", CONTACT_THRESHOLD)
    return plot_contact(out / "contact_wrench.png", run, threshold)


def _dampers(run: Run, summary: dict[str, Any], out: Path, opt: FigureOptions) -> Path | None:
    from dock_tools.figures.dampers import plot_dampers

    return plot_dampers(out / "dampers.png", run)


def _animation(run: Run, summary: dict[str, Any], out: Path, opt: FigureOptions) -> Path | None:
    if not opt.animation:
        return None
    from dock_tools.animation import report_animation

    return report_animation(run, summary, out, opt.max_frames)


def _film_strip(run: Run, summary: dict[str, Any], out: Path, opt: FigureOptions) -> Path | None:
    from dock_tools.animation import report_film_strip

    return report_film_strip(run, summary, out, opt.max_frames)


#: Everything a report writes besides summary.md and summary.json, in this order; each
#: output's file is listed under "figures" in the summary. A new output (an animation, ...)
#: is one more entry here.
OUTPUTS: list[OutputWriter] = [_joints, _base, _contact, _dampers, _animation, _film_strip]


@dataclass
class ReportFiles:
    """What :func:`make_report` wrote."""

    output: Path
    figures: list[Path]
    markdown: Path
    json: Path
    summary: dict[str, Any]
    #: wall time [s] each output took (file name, or the output's name when it wrote
    #: nothing), reading the bag ("read") and the summaries ("summary") included
    seconds: dict[str, float] = field(default_factory=dict)

    @property
    def paths(self) -> list[Path]:
        return [*self.figures, self.markdown, self.json]


def default_output(bag: str | os.PathLike[str]) -> Path:
    """``<BAG>/report`` for a bag folder, ``<dir>/<stem>-report`` for a bare .mcap file."""
    bag = Path(bag)
    return bag.parent / f"{bag.stem}-report" if bag.is_file() else bag / "report"


def make_report(
    bag: str | os.PathLike[str],
    output: str | os.PathLike[str] | None = None,
    *,
    joints_from: str = "auto",
    time_origin: str = "scenario",
    fraction: float = SETTLING_FRACTION,
    hold: float = SETTLING_HOLD_S,
    threshold: float = CONTACT_THRESHOLD,
    figure_options: FigureOptions | None = None,
) -> ReportFiles:
    """Read ``bag``, write the outputs, summary.md and summary.json into ``output``.

    Figures (each only when the bag has its data): joints.png, base_velocity.png,
    contact_wrench.png (only if the wrench is non-zero somewhere), dampers.png,
    animation.gif and film_strip.png (from /dock/markers, :mod:`dock_tools.animation`).
    """
    from dock_tools.run_reader import read_run

    opt = FigureOptions() if figure_options is None else figure_options
    seconds: dict[str, float] = {}
    started = time.perf_counter()
    run = read_run(bag, joints_from=joints_from, time_origin=time_origin)
    out = Path(output) if output is not None else default_output(bag)
    out.mkdir(parents=True, exist_ok=True)
    summary = summarize(run, fraction, hold, threshold)
    seconds["read"] = time.perf_counter() - started
    figures = []
    for write in OUTPUTS:
        t0 = time.perf_counter()
        path = write(run, summary, out, opt)
        seconds[path.name if path is not None else write.__name__.lstrip("_")] = (
            time.perf_counter() - t0
        )
        if path is not None:
            figures.append(path)
    t0 = time.perf_counter()
    summary["figures"] = [p.name for p in figures]
    md = out / "summary.md"
    md.write_text(summary_markdown(summary, summary["figures"]), encoding="utf-8")
    js = out / "summary.json"
    js.write_text(json.dumps(jsonable(summary), indent=2, allow_nan=False) + "\n", encoding="utf-8")
    seconds["summary"] = time.perf_counter() - t0
    return ReportFiles(out, figures, md, js, summary, seconds)
