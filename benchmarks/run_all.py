"""Run every benchmark script in this folder (``make bench``) and print one summary table.

Each ``bench_*.py`` runs in its own process, one after the other; its output streams
through, and the lines of its final summary (everything after a line starting with
"summary") are collected into the table printed at the end, with the machine load.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

#: Order: cheapest first; bench_optimizer (which runs the paper's 100-run study) last.
ORDER = (
    "bench_derivative.py",
    "bench_tolerance.py",
    "bench_sim.py",
    "bench_recorder.py",
    "bench_optimizer.py",
)


def main() -> int:
    here = Path(__file__).parent
    scripts = sorted(
        here.glob("bench_*.py"),
        key=lambda p: (ORDER.index(p.name) if p.name in ORDER else len(ORDER), p.name),
    )
    rc = 0
    table: list[tuple[str, list[str]]] = []
    start_load = os.getloadavg()
    for script in scripts:
        print(f"\n=== {script.name} ===", flush=True)
        proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True)
        lines: list[str] = []
        assert proc.stdout is not None
        for line in proc.stdout:
            print(line, end="", flush=True)
            lines.append(line.rstrip("\n"))
        rc |= proc.wait()
        cut = max((i for i, s in enumerate(lines) if s.lower().startswith("summary")), default=None)
        table.append((script.name, lines[cut:] if cut is not None else lines[-12:]))
    print(
        f"\n=== make bench summary ({os.cpu_count()} cores; load average "
        f"{start_load[0]:.2f} at start, {os.getloadavg()[0]:.2f} at the end) ==="
    )
    for name, lines in table:
        print(f"\n{name}")
        for s in lines:
            print(f"  {s}")
    return rc


if __name__ == "__main__":
    sys.exit(main())
