"""A bound on the middleware's teardown (no rclpy here).

Fast DDS 2.14.5 (the Jazzy wheels) can spin for ever inside ``destroy_participant``
(``DomainParticipant::set_listener`` waiting on a discovery callback): seen once in about
600 short-lived processes started ten at a time by ``docs/discovery_latency.py``, at
100 % CPU for 13 minutes. Everything a process owes its user (bag closed, samples
acknowledged, output printed) is done before the participant goes, so a teardown that
has not finished within TEARDOWN_S ends the process with the exit code it was going to
have, and one line on stderr.

That spin can also hold the GIL (seen in ``ros2 param dump`` under two parallel test
workers: ``destroy_node`` at 100 % CPU for minutes, in ``clock_gettime`` with the GIL),
and then no Python thread runs, the timer of :func:`bounded` included. So
:func:`bounded` also arms faulthandler's watchdog, a C thread that needs no GIL, one
second later: it ends the process with exit code 1 (its thread dump goes to
``os.devnull``), where the timer could not.
"""

from __future__ import annotations

import faulthandler
import os
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager

#: Longest time given to rclpy/DDS teardown [s].
TEARDOWN_S = 5.0
#: After this much more [s], faulthandler's watchdog ends a teardown that holds the GIL.
HARD_GRACE_S = 1.0
_DEVNULL = open(os.devnull, "w")  # noqa: SIM115 (the watchdog's dump, for the process's life)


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
    """Run the block (node destroy, rclpy shutdown); past ``seconds``, ``os._exit(code)``
    (one line on stderr), and past ``seconds + HARD_GRACE_S`` exit code 1 from
    faulthandler's watchdog when the block holds the GIL (module docstring)."""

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
    faulthandler.dump_traceback_later(seconds + HARD_GRACE_S, exit=True, file=_DEVNULL)
    try:
        yield
    finally:
        faulthandler.cancel_dump_traceback_later()
        timer.cancel()
