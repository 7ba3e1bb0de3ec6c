"""``dock simulate --campaign DIR --case ID``: one campaign case alone, same numbers.

Reads ``DIR/config.yaml``, draws case ID's inputs from (seed, ID), runs it exactly as
the campaign did and prints its row as JSON, with ``matches_campaign_table``: whether
every column equals the row ``DIR/cases.jsonl`` holds for that case (null if the
campaign has not run it).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from dock_tools.commands.options import fail


def _json_ready(v: Any) -> Any:
    return None if isinstance(v, float) and math.isnan(v) else v


def simulate_case(campaign: str | None, case_id: int | None, output: str | None) -> int:
    from dock_tools.campaign.cases import run_case
    from dock_tools.campaign.config import ConfigError, parse_config
    from dock_tools.campaign.store import CampaignStore, same_row, table_row

    if campaign is None or case_id is None:
        return fail("simulate", "--campaign DIR and --case ID go together")
    if output is not None:
        return fail(
            "simulate", "--output is not available with --campaign (the case's row is the output)"
        )
    store = CampaignStore(campaign)
    try:
        raw = store.stored_config()
    except (OSError, ValueError) as err:
        return fail("simulate", f"{campaign}: cannot read config.yaml ({err})")
    if raw is None:
        return fail("simulate", f"{Path(campaign) / 'config.yaml'}: no campaign there")
    try:
        config = parse_config(raw, str(Path(campaign) / "config.yaml"))
    except ConfigError as err:
        return fail("simulate", str(err))
    if not 0 <= case_id < config.cases:
        return fail("simulate", f"--case must be in [0, {config.cases}), got {case_id}")
    row = table_row(config, run_case(config, case_id))
    stored = store.load().get(case_id)
    match = None if stored is None else same_row(row, table_row(config, stored))
    print(
        json.dumps({**{k: _json_ready(v) for k, v in row.items()}, "matches_campaign_table": match})
    )
    return 0 if match is not False else 1
