"""What the command line prints for a newcomer (issue 13): the optimiser's progress."""

from __future__ import annotations

import io

from dock_tools.commands.optimize import ProgressBar


def test_progress_bar_prints_every_iteration_when_not_a_terminal() -> None:
    out = io.StringIO()
    bar = ProgressBar(stream=out)
    for k in (1, 2, 3):
        bar.update(k, 100, 1.2 - 0.1 * k, 30 * k, 0.5)
    bar.close()
    lines = out.getvalue().splitlines()
    assert [line.split()[1] for line in lines[:3]] == ["1/100", "2/100", "3/100"]
    assert lines[3] == "stopped after iteration 3 of 100"
    assert "F_g=0.9000" in lines[2]
