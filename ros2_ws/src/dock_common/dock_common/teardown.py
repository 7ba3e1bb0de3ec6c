"""A bound on the middleware's teardown (no rclpy here).

Fast DDS 2.14.5 (the Jazzy wheels) can spin for ever inside ``destroy_participant``
(``DomainParticipant::set_listener`` waiting on a discovery callback): seen once in about
600 short-lived processes started ten at a time by ``docs/discovery_latency.py``, at
100 % CPU for 13 minutes. Everything a process owes its user (bag closed, samples
acknowledged, output printed) is done before the participant goes, so a teardown that
has not finished within TEARDOWN_S ends the process with the exit code it was going to
have, and one line on stderr.
"""

from __future__ import annotations

import os
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

#: Longest time given to rclpy/DDS teardown [s].
TEARDOWN_S = 5.0


def exit_now(code: int) -> None:
    """End the process with ``code`` once everything it owes is done: stdout and stderr
    flushed, then ``os._exit``, skipping the interpreter's finalisation.

    That finalisation (module teardown, then the destructors of rclpy's, Fast DDS's and
    numba's globals) came after every node had destroyed its node and shut rclpy down,
    and took 1.2 to 3.2 s per node at a load of 12 to 18 (issue 21 item 27: with a SIGINT
    to ``dock up``'s group, the last node exited after 4.1 s, 0.9 s without it).
    """
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):  # closed, or a reader that has gone
            pass
    os._exit(code)


@contextmanager
def bounded(code: int = 0, seconds: float = TEARDOWN_S, what: str = "") -> Iterator[None]:
    """Run the block (node destroy, rclpy shutdown); past ``seconds``, ``os._exit(code)``."""

    def give_up() -> None:
        print(
            f"{what or 'exit'}: middleware teardown did not finish in {seconds:g} s; exiting",
            file=sys.stderr,
        )
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)

    timer = threading.Timer(seconds, give_up)
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()
