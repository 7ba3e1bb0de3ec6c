"""A client's outbox: what the bridge has to send it, bounded, with drops counted.

Messages arrive on the ROS executor's thread at the rate the graph publishes them; a
client reads them at the rate its network and app allow. The outbox sits between the
two so that neither waits for the other: :meth:`Outbox.put_data` never blocks and never
grows the queue past ``depth`` data messages. When it is full the *oldest* data message
is dropped (a live view wants the newest state) and counted. Control messages
(advertise, unadvertise, status) are never dropped: they are few, and a client that
missed one would show the wrong topics; past ``control_limit`` of them waiting the
client is declared stuck (:attr:`Outbox.overflowed`) and the server disconnects it.

The sender side (the server's asyncio task) takes with :meth:`Outbox.take`; when the
outbox is empty it records that it waits, and the next put calls ``wake`` once (from
the producer's thread: ``wake`` must be thread-safe, e.g. ``loop.call_soon_threadsafe``).
No asyncio, no rclpy: unit-tested directly.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

Frame = bytes | str


@dataclass(frozen=True)
class OutboxStats:
    """Counters of one outbox (since it was made)."""

    queued: int  #: data messages put
    sent: int  #: data messages taken for sending
    dropped: int  #: data messages dropped because the outbox was full
    waiting: int  #: data messages waiting now


class Outbox:
    """A bounded two-lane queue (control first, then data) with drop counting.

    Args:
        depth: most data messages held; a put beyond it drops the oldest.
        wake: called (once per wait) when something arrives for a waiting sender.
        control_limit: most control messages held before :attr:`overflowed` is set.
    """

    def __init__(
        self, depth: int, wake: Callable[[], None] = lambda: None, control_limit: int = 1024
    ) -> None:
        if depth < 1:
            raise ValueError(f"outbox depth must be >= 1, got {depth}")
        self.depth = int(depth)
        self.control_limit = int(control_limit)
        self._wake = wake
        self._lock = threading.Lock()
        self._data: deque[Frame] = deque()
        self._control: deque[Frame] = deque()
        self._waiting = False
        self._closed = False
        self.overflowed = False
        self._queued = 0
        self._sent = 0
        self._dropped = 0

    def put_data(self, frame: Frame) -> bool:
        """Queue a data message; True when an older one was dropped to make room."""
        with self._lock:
            if self._closed:
                return False
            dropped = len(self._data) >= self.depth
            if dropped:
                self._data.popleft()
                self._dropped += 1
            self._data.append(frame)
            self._queued += 1
            wake = self._waiting
            self._waiting = False
        if wake:
            self._wake()
        return dropped

    def put_control(self, frame: Frame) -> None:
        """Queue a control message (sent before any waiting data, never dropped)."""
        with self._lock:
            if self._closed:
                return
            self._control.append(frame)
            if len(self._control) > self.control_limit:
                self.overflowed = True
            wake = self._waiting
            self._waiting = False
        if wake:
            self._wake()

    def take(self) -> Frame | None:
        """The next message to send, control first; None (and a wake to come) when empty."""
        with self._lock:
            if self._control:
                return self._control.popleft()
            if self._data:
                self._sent += 1
                return self._data.popleft()
            self._waiting = not self._closed
            return None

    def close(self) -> None:
        """Drop what is waiting and accept nothing more (the client is gone)."""
        with self._lock:
            self._closed = True
            self._data.clear()
            self._control.clear()

    def stats(self) -> OutboxStats:
        with self._lock:
            return OutboxStats(self._queued, self._sent, self._dropped, len(self._data))
