"""What one campaign case costs, for dock design's budget (docs/dock-design.md).

    python benchmarks/profile_design_case.py

Runs cases 1..5 of docs/campaigns/docking.yaml (passive damping2 and the controller
mode skyhook_on_off) and of docs/campaigns/pulse.yaml (damping2) through
dock_tools.campaign.cases.run_case, after one case to load the compiled kernels, and
prints the mean wall seconds per case; for docking also without the contact
refinement and at rtol 1e-5. One process, one core.
"""

from __future__ import annotations

import time
from pathlib import Path

from dock_tools.campaign.cases import run_case
from dock_tools.campaign.config import load_config, parse_config

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    for name, modes in (("docking", ["damping2", "skyhook_on_off"]), ("pulse", ["damping2"])):
        config = load_config(ROOT / "docs" / "campaigns" / f"{name}.yaml")
        for mode in modes:
            raw = {**config.raw, "dispersions": {**config.raw["dispersions"], "mode": mode}}
            run_case(parse_config(raw), 0)  # load the kernels
            variants: list[dict] = [{}, {"rtol": 1e-5, "atol": 1e-7}]
            if name == "docking":
                variants.insert(1, {"refine_dt_s": 0.0})
            for extra in variants:
                c = parse_config({**raw, **extra})
                t0 = time.perf_counter()
                for i in range(1, 6):
                    row = run_case(c, i)
                per_case = (time.perf_counter() - t0) / 5
                print(f"{name:8s} {mode:15s} {extra!s:32s} {per_case:.3f} s/case ({row['status']})")


if __name__ == "__main__":
    main()
