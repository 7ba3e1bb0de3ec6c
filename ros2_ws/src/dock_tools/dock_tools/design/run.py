"""A design run into its folder: config check, search, baseline, verification, files."""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import yaml

from dock_tools.campaign.config import ConfigError
from dock_tools.design.candidate import campaign_raw, objectives_of, values_of
from dock_tools.design.config import DesignConfig
from dock_tools.design.search import EVALUATIONS, RowStore, Trial, front, run_pairs, search

CONFIG_FILE = "design.yaml"


def open_folder(design: DesignConfig, out_dir: Path) -> None:
    """Create ``out_dir`` for ``design`` or check it holds the same design (resume)."""
    from dock_tools.campaign.store import _first_difference

    path = out_dir / CONFIG_FILE
    if path.exists():
        diff = _first_difference(yaml.safe_load(path.read_text()), design.raw)
        if diff is not None:
            raise ConfigError(
                f"{diff}: differs from the design already in {out_dir} (resume needs the "
                "same config; choose another --out)"
            )
        return
    out_dir.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(design.raw, sort_keys=False, allow_unicode=True))


def baseline_trial(
    design: DesignConfig, trials: list[Trial], out_dir: Path, engine: Any, chunk: int
) -> Trial:
    """The baseline over the design cases (trial 0 when it was in the search space)."""
    values = values_of(design, {})
    values.update({k: v for k, v in design.baseline.items() if k in values})
    from dock_tools.design.candidate import key_of

    key = key_of(values)
    for t in trials:
        if t.key == key:
            return t
    store = RowStore(out_dir / EVALUATIONS)
    store.load()
    n = design.campaign.cases
    run_pairs(
        store, {key: campaign_raw(design, values)}, [(key, c) for c in range(n)], engine, chunk
    )
    rows = [store.rows[(key, c)] for c in range(n)]
    return Trial(-1, -1, {}, values, objectives_of(design, values, rows), rows=rows)


def run_design(
    design: DesignConfig, out_dir: Path, engine: Any, *, chunk: int = 4, progress: bool = True
) -> dict[str, Any]:
    """Search, verify and report (see dock_tools.design); summary.json's content."""
    from dock_tools.design.report import verify, write_outputs

    open_folder(design, out_dir)
    trials, info = search(design, out_dir, engine, chunk=chunk, progress=progress)
    base = baseline_trial(design, trials, out_dir, engine, chunk)
    t0 = time.monotonic()
    chosen = [t.values for t in front(trials) if t.key != base.key][: design.verify]
    holdout = verify(design, [base.values, *chosen], out_dir, engine, chunk, progress)
    info["verify_wall_s"] = time.monotonic() - t0
    return write_outputs(design, trials, base, holdout, out_dir, info)
