"""``dock tables``: the paper's tables recomputed with our model, beside the paper's.

Table 5: the vibration peaks within 50 s of the Section 5.1 collision for the two
stiffness sets of Table 4 (Table 3 damping), in the paper's units, with the fitness
F_g of eq. (21) (equal weights) and the feasibility against Table 1.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from dock_common import paper_tables as P
from dock_common.units import displacement_to_paper, stiffness_to_paper
from dock_sim.simulation import simulate

ROWS = {"min_fitness": P.STIFFNESS_MIN_FITNESS, "max_fitness": P.STIFFNESS_MAX_FITNESS}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--json", action="store_true", help="one JSON object instead of Markdown")


def fitness(peaks: np.ndarray) -> float:
    """Eq. (21) with equal weights a_i = 1/4."""
    return float(np.mean(P.CONTROL_AMPLITUDE / peaks))


def main(args: argparse.Namespace) -> int:
    results = {}
    for name, k in ROWS.items():
        tr = simulate(k, P.DAMPING_TABLE3, None, P.HORIZON_SECTION_51)
        results[name] = {
            "stiffness_paper_units": stiffness_to_paper(k).round(4).tolist(),
            "peaks_ours": displacement_to_paper(tr.peaks).round(2).tolist(),
            "peaks_paper": displacement_to_paper(P.PEAKS_TABLE5[name]).round(2).tolist(),
            "fitness_ours": round(fitness(tr.peaks), 4),
            "fitness_paper_peaks": round(fitness(P.PEAKS_TABLE5[name]), 4),
            "within_limited": bool(np.all(tr.peaks <= P.LIMITED_AMPLITUDE)),
        }
    if args.json:
        print(json.dumps(results))
        return 0
    print("Table 5, vibration peaks within 50 s (Section 5.1 load, Table 3 damping)\n")
    print(
        "| stiffness (Table 4) | source | Gyro-X [deg] | Gyro-Y [deg] | Gyro-Z [deg] "
        "| Slide-Z [mm] | F_g (eq. 21) | within limited amplitudes |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for name, r in results.items():
        for src, key, fg in (
            ("paper", "peaks_paper", "fitness_paper_peaks"),
            ("ours", "peaks_ours", "fitness_ours"),
        ):
            cells = " | ".join(f"{v:.1f}" for v in r[key])
            limited = P.LIMITED_AMPLITUDE
            ok = (
                bool(np.all(P.PEAKS_TABLE5[name] <= limited))
                if src == "paper"
                else r["within_limited"]
            )
            verdict = "yes" if ok else "**no** (infeasible: F_g is not meaningful)"
            print(f"| {name.replace('_', ' ')} | {src} | {cells} | {r[fg]:.3f} | {verdict} |")
    return 0
