"""A campaign folder: its config, the append-only per-case results and the final table.

``DIR/config.yaml``   the normalised config (defaults filled in); a second run with
                      the same folder must bring the same config, and resumes;
``DIR/cases.jsonl``   one JSON line per finished case, appended and fsync'd as results
                      arrive, so a campaign killed at any point loses no finished case
                      (a line cut short by the kill is dropped on resume and the case
                      runs again; a damaged line elsewhere goes to cases.jsonl.rejected);
``DIR/cases.csv``     every case by id: inputs, then results (written at the end from
                      cases.jsonl, so it is the same whatever the engine or worker count).
"""

from __future__ import annotations

import csv
import json
import math
import os
import sys
from pathlib import Path
from typing import Any

import yaml

from dock_tools.campaign.cases import result_columns
from dock_tools.campaign.config import CampaignConfig, ConfigError, dump_config

CONFIG_FILE = "config.yaml"
RESULTS_FILE = "cases.jsonl"
TABLE_FILE = "cases.csv"
#: Row keys kept in cases.jsonl but not in the table (they differ from run to run).
VOLATILE = ("wall_s",)


def table_columns(config: CampaignConfig) -> list[str]:
    return ["case_id", *config.input_columns(), *result_columns(config.scenario)]


def _first_difference(a: Any, b: Any, prefix: str = "") -> str | None:
    if isinstance(a, dict) and isinstance(b, dict):
        for k in sorted(set(a) | set(b)):
            d = _first_difference(a.get(k), b.get(k), f"{prefix}{k}.")
            if d:
                return d
        return None
    return None if a == b else prefix.rstrip(".") or "(root)"


class CampaignStore:
    """The files of one campaign folder (see the module docstring)."""

    def __init__(self, directory: str | Path) -> None:
        self.dir = Path(directory)
        self.results = self.dir / RESULTS_FILE

    # -------------------------------------------------------------- config
    def stored_config(self) -> dict[str, Any] | None:
        path = self.dir / CONFIG_FILE
        if not path.exists():
            return None
        return yaml.safe_load(path.read_text())

    def open(self, config: CampaignConfig) -> None:
        """Create the folder for ``config``, or check that it holds the same campaign."""
        stored = self.stored_config()
        if stored is not None:
            diff = _first_difference(stored, config.raw)
            if diff is not None:
                raise ConfigError(
                    f"{diff}: differs from the campaign already in {self.dir} "
                    "(resume needs the same config; choose another --out)"
                )
            return
        self.dir.mkdir(parents=True, exist_ok=True)
        tmp = self.dir / (CONFIG_FILE + ".tmp")
        with open(tmp, "w") as fh:
            fh.write(dump_config(config))
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.dir / CONFIG_FILE)

    # -------------------------------------------------------------- results
    def load(self) -> dict[int, dict[str, Any]]:
        """Every finished case by id. A last line without its newline (the process was
        killed while writing it) is cut from the file: that case runs again. A line in
        the middle that is not a case row (not JSON, or no ``case_id``: the file was
        damaged) is moved to ``cases.jsonl.rejected`` with a warning on stderr: its case
        runs again too, and nothing is lost."""
        rows: dict[int, dict[str, Any]] = {}
        if not self.results.exists():
            return rows
        with open(self.results, "rb+") as fh:
            data = fh.read()
            good = data.rfind(b"\n") + 1
            if good < len(data):
                fh.truncate(good)
                fh.flush()
                os.fsync(fh.fileno())
        kept: list[bytes] = []
        rejected: list[tuple[int, bytes]] = []
        for number, line in enumerate(data[:good].splitlines(), start=1):
            row = _case_row(line)
            if row is None:
                rejected.append((number, line))
                continue
            kept.append(line)
            rows.setdefault(int(row["case_id"]), row)
        if rejected:
            self._reject(kept, rejected)
        return rows

    def _reject(self, kept: list[bytes], rejected: list[tuple[int, bytes]]) -> None:
        """Move the ``rejected`` lines of cases.jsonl aside (appended to
        cases.jsonl.rejected), rewrite it with the ``kept`` ones, and say so."""
        aside = self.results.with_name(RESULTS_FILE + ".rejected")
        with open(aside, "ab") as fh:
            fh.write(b"".join(line + b"\n" for _, line in rejected))
            fh.flush()
            os.fsync(fh.fileno())
        tmp = self.results.with_name(RESULTS_FILE + ".tmp")
        with open(tmp, "wb") as fh:
            fh.write(b"".join(line + b"\n" for line in kept))
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.results)
        numbers = ", ".join(str(n) for n, _ in rejected[:5]) + (
            ", ..." if len(rejected) > 5 else ""
        )
        print(
            f"dock campaign: warning: {self.results}: {len(rejected)} line(s) are not case "
            f"rows (line {numbers}); moved to {aside.name}, those cases run again",
            file=sys.stderr,
        )

    def append(self, rows: list[dict[str, Any]]) -> None:
        """Append finished cases and fsync before returning."""
        if not rows:
            return
        text = "".join(json.dumps(r, allow_nan=True) + "\n" for r in rows)
        with open(self.results, "a") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())

    # -------------------------------------------------------------- table
    def write_table(self, config: CampaignConfig, rows: dict[int, dict[str, Any]]) -> Path:
        """cases.csv: one row per case in id order, floats written to round-trip."""
        path = self.dir / TABLE_FILE
        cols = table_columns(config)
        tmp = path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as fh:
            w = csv.writer(fh)
            w.writerow(cols)
            for cid in sorted(rows):
                w.writerow([format_value(rows[cid].get(c)) for c in cols])
        os.replace(tmp, path)
        return path


def _case_row(line: bytes) -> dict[str, Any] | None:
    """The row of one cases.jsonl line, or None if it is not one (damaged)."""
    try:
        row = json.loads(line)
    except (ValueError, UnicodeDecodeError):
        return None
    if not isinstance(row, dict):
        return None
    cid = row.get("case_id")
    if isinstance(cid, bool) or not isinstance(cid, int) or cid < 0:
        return None
    return row


def format_value(v: Any) -> str:
    """CSV cell: repr for floats (exact round trip), '' for None, true/false."""
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return str(v)


def table_row(config: CampaignConfig, row: dict[str, Any]) -> dict[str, Any]:
    """The table's columns of a row (volatile keys dropped)."""
    return {c: row.get(c) for c in table_columns(config)}


def same_row(a: dict[str, Any], b: dict[str, Any]) -> bool:
    """Exact equality, NaN equal to NaN."""
    if a.keys() != b.keys():
        return False
    for k in a:
        x, y = a[k], b[k]
        if isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y):
            continue
        if x != y or type(x) is not type(y):
            return False
    return True
