"""The bridge's WebSocket server: the Foxglove protocol over the ``websockets`` library.

:class:`BridgeServer` runs an asyncio loop in a thread of its own. The ROS side calls
it from the executor's thread and never waits on a client:

- :meth:`BridgeServer.advertise` / :meth:`BridgeServer.unadvertise`: channels come and go
  with the graph; every client is told (control messages, never dropped);
- :meth:`BridgeServer.publish`: one message of a channel, forwarded as it arrived (its
  CDR bytes untouched) to the clients subscribed to that channel, and only to them,
  through each client's :class:`~dock_foxglove.outbox.Outbox` (bounded, the oldest data
  message dropped and counted when a client reads too slowly);
- ``on_first_subscribe`` / ``on_last_unsubscribe`` (called on the server's thread) tell
  the ROS side when a channel gains its first subscriber or loses its last, so that the
  bridge subscribes to a ROS topic only while somebody watches it;
- latched channels (:meth:`BridgeServer.set_latched`, for transient-local topics such as
  ``/robot_description``) keep their last messages for clients that subscribe later.

A client that vanishes (closed socket, or no answer to the keep-alive ping within
``ping_timeout`` s, which also ends a client that stopped reading) is removed with its
subscriptions; drops are logged every ``drop_report_period`` s per client and the
totals when it leaves. No rclpy here.
"""

from __future__ import annotations

import asyncio
import itertools
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.exceptions import ConnectionClosed

from dock_foxglove import protocol as P
from dock_foxglove.outbox import Outbox, OutboxStats

Log = Callable[[str, str], None]
"""``log(level, text)`` with level one of "info", "warning", "error"."""

#: Longest a client's handshake may take, and the close handshake on stop [s].
HANDSHAKE_TIMEOUT_S = 5.0
#: Largest text frame a client may send [bytes] (subscribe lists are small).
MAX_CLIENT_MESSAGE = 1 << 20


@dataclass
class ClientInfo:
    """One connected client, as the drop report and the tests see it."""

    id: int
    address: str
    connected_at: float
    subscriptions: dict[int, int] = field(default_factory=dict)  #: sub id → channel id
    stats: OutboxStats = OutboxStats(0, 0, 0, 0)


@dataclass
class _Client:
    id: int
    address: str
    outbox: Outbox
    connected_at: float
    subscriptions: dict[int, int] = field(default_factory=dict)  # sub id → channel id
    wants_graph: bool = False
    reported_drops: int = 0
    closed_by_server: str = ""


def _address(ws: ServerConnection) -> str:
    peer = ws.remote_address
    if isinstance(peer, tuple) and len(peer) >= 2:
        host = f"[{peer[0]}]" if ":" in str(peer[0]) else str(peer[0])
        return f"{host}:{peer[1]}"
    return str(peer)


class BridgeServer:
    """A Foxglove WebSocket server fed from another thread; see the module docstring.

    Args:
        name: the server name shown in the app.
        host, port: where to listen (port 0: a free port, see :attr:`port`).
        client_queue_depth: most data messages waiting per client before drops.
        on_first_subscribe, on_last_unsubscribe: channel id → None, on the server's thread.
        log: ``log(level, text)``.
        drop_report_period: how often a client's new drops are logged [s].
        send_buffer_bytes: the kernel send buffer of each client socket (0: the system's).
        ping_interval, ping_timeout: keep-alive; a client silent this long is dropped [s].
        control_limit: most control messages waiting per client before it is disconnected.
    """

    def __init__(
        self,
        *,
        name: str,
        host: str,
        port: int,
        client_queue_depth: int,
        on_first_subscribe: Callable[[int], None],
        on_last_unsubscribe: Callable[[int], None],
        log: Log,
        drop_report_period: float = 5.0,
        send_buffer_bytes: int = 0,
        ping_interval: float = 10.0,
        ping_timeout: float = 10.0,
        control_limit: int = 1024,
    ) -> None:
        self.name = name
        self.host = host
        self._requested_port = int(port)
        self.client_queue_depth = int(client_queue_depth)
        self._on_first = on_first_subscribe
        self._on_last = on_last_unsubscribe
        self._log = log
        self.drop_report_period = float(drop_report_period)
        self.send_buffer_bytes = int(send_buffer_bytes)
        self.ping_interval = float(ping_interval)
        self.ping_timeout = float(ping_timeout)
        self.control_limit = int(control_limit)
        self.session_id = str(time.time_ns())
        self._loop = asyncio.new_event_loop()
        self._thread: threading.Thread | None = None
        self._server: Server | None = None
        self._start_error: BaseException | None = None
        self._ids = itertools.count(1)
        self._lock = threading.Lock()
        self._channels: dict[int, P.ChannelSpec] = {}
        self._clients: dict[int, _Client] = {}
        # channel id → ((outbox, subscription id), ...): read by publish() without a lock
        self._routes: dict[int, tuple[tuple[Outbox, int], ...]] = {}
        self._latched: dict[int, deque[tuple[int, bytes]]] = {}
        self._graph = P.EMPTY_GRAPH
        self.port = 0

    # ------------------------------------------------------------------ lifecycle
    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"ws://{host}:{self.port}"

    def start(self) -> None:
        """Listen (in the server's thread); returns once listening.

        Raises:
            OSError: the address cannot be bound (in use, not on this host).
        """
        ready = threading.Event()
        self._thread = threading.Thread(
            target=self._run, args=(ready,), name="foxglove-websocket", daemon=True
        )
        self._thread.start()
        ready.wait()
        if self._start_error is not None:
            self._thread.join()
            raise self._start_error

    def _run(self, ready: threading.Event) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            self._server = self._loop.run_until_complete(self._open())
        except (OSError, ValueError) as exc:
            self._start_error = exc
            ready.set()
            self._loop.close()
            return
        ready.set()
        report = self._loop.create_task(self._report_drops())
        try:
            self._loop.run_forever()
        finally:
            report.cancel()
            self._loop.run_until_complete(asyncio.sleep(0))
            self._loop.close()

    async def _open(self) -> Server:
        server = await serve(
            self._serve,
            self.host,
            self._requested_port,
            # a client that does not offer foxglove.websocket.v1 gets HTTP 400
            subprotocols=[P.SUBPROTOCOL],  # type: ignore[list-item]
            open_timeout=HANDSHAKE_TIMEOUT_S,
            close_timeout=HANDSHAKE_TIMEOUT_S,
            ping_interval=self.ping_interval,
            ping_timeout=self.ping_timeout,
            max_size=MAX_CLIENT_MESSAGE,
            compression=None,
        )
        self.port = int(server.sockets[0].getsockname()[1])
        return server

    def stop(self) -> None:
        """Close every connection and the listening socket; idempotent."""
        thread = self._thread
        if thread is None or not thread.is_alive():
            return

        async def close() -> None:
            if self._server is not None:
                self._server.close()
                try:
                    await asyncio.wait_for(self._server.wait_closed(), HANDSHAKE_TIMEOUT_S)
                except TimeoutError:
                    pass

        try:
            asyncio.run_coroutine_threadsafe(close(), self._loop).result(2 * HANDSHAKE_TIMEOUT_S)
        except Exception as exc:  # a loop already stopping; the thread is a daemon anyway
            self._log("warning", f"closing the WebSocket server: {exc}")
        self._loop.call_soon_threadsafe(self._loop.stop)
        thread.join(HANDSHAKE_TIMEOUT_S)

    # ------------------------------------------------------------------ ROS side
    def advertise(self, channels: Iterable[P.ChannelSpec]) -> None:
        """Make channels available (thread-safe)."""
        specs = list(channels)
        if specs:
            self._loop.call_soon_threadsafe(self._advertise, specs)

    def unadvertise(self, channel_ids: Iterable[int]) -> None:
        """Withdraw channels (thread-safe); their subscriptions end."""
        ids = list(channel_ids)
        if ids:
            self._loop.call_soon_threadsafe(self._unadvertise, ids)

    def set_latched(self, channel_id: int, depth: int) -> None:
        """Keep the last ``depth`` messages of a channel for clients that subscribe later."""
        with self._lock:
            self._latched[channel_id] = deque(maxlen=max(1, int(depth)))

    def publish(self, channel_id: int, log_time_ns: int, payload: bytes) -> None:
        """Forward one message to the channel's subscribers (thread-safe, never blocks)."""
        if channel_id in self._latched:
            with self._lock:
                cache = self._latched.get(channel_id)
                if cache is not None:
                    cache.append((log_time_ns, payload))
                routes = self._routes.get(channel_id, ())
        else:
            routes = self._routes.get(channel_id, ())
        for outbox, sub_id in routes:
            outbox.put_data(P.message_data(sub_id, log_time_ns, payload))

    @property
    def graph_wanted(self) -> bool:
        """Whether a client has asked for the connection graph."""
        return any(c.wants_graph for c in list(self._clients.values()))

    def set_graph(self, graph: P.GraphSnapshot) -> None:
        """The current ROS graph, for clients of the connection graph (thread-safe)."""
        self._loop.call_soon_threadsafe(self._set_graph, graph)

    def clients(self) -> list[ClientInfo]:
        """A snapshot of the connected clients (thread-safe)."""
        return [
            ClientInfo(c.id, c.address, c.connected_at, dict(c.subscriptions), c.outbox.stats())
            for c in list(self._clients.values())
        ]

    # ------------------------------------------------------------------ server thread
    def _advertise(self, specs: list[P.ChannelSpec]) -> None:
        for spec in specs:
            self._channels[spec.id] = spec
        message = P.advertise(specs)
        for client in self._clients.values():
            client.outbox.put_control(message)

    def _unadvertise(self, ids: list[int]) -> None:
        gone = [i for i in ids if self._channels.pop(i, None) is not None]
        if not gone:
            return
        for client in self._clients.values():
            for sub_id, channel_id in list(client.subscriptions.items()):
                if channel_id in gone:
                    del client.subscriptions[sub_id]
            client.outbox.put_control(P.unadvertise(gone))
        with self._lock:
            for channel_id in gone:
                self._latched.pop(channel_id, None)
                had = bool(self._routes.pop(channel_id, ()))
                if had:
                    self._on_last(channel_id)

    def _set_graph(self, graph: P.GraphSnapshot) -> None:
        update = P.connection_graph_update(self._graph, graph)
        self._graph = graph
        if update is not None:
            for client in self._clients.values():
                if client.wants_graph:
                    client.outbox.put_control(update)

    def _rebuild_routes(self, channel_id: int) -> None:
        """Recompute one channel's routes (caller holds the lock); first/last callbacks."""
        had = bool(self._routes.get(channel_id))
        routes = tuple(
            (c.outbox, sub_id)
            for c in self._clients.values()
            for sub_id, cid in c.subscriptions.items()
            if cid == channel_id
        )
        if routes:
            self._routes[channel_id] = routes
        else:
            self._routes.pop(channel_id, None)
        if routes and not had:
            self._on_first(channel_id)
        elif had and not routes:
            self._on_last(channel_id)

    def _subscribe(self, client: _Client, request: P.Subscribe) -> None:
        problems = []
        for sub_id, channel_id in request.subscriptions:
            if sub_id in client.subscriptions:
                problems.append(f"subscription id {sub_id} is in use")
                continue
            if channel_id not in self._channels:
                problems.append(f"no channel {channel_id}")
                continue
            with self._lock:
                client.subscriptions[sub_id] = channel_id
                self._rebuild_routes(channel_id)
                for log_time, payload in self._latched.get(channel_id, ()):
                    client.outbox.put_data(P.message_data(sub_id, log_time, payload))
        if problems:
            client.outbox.put_control(
                P.status(P.STATUS_WARNING, "subscribe: " + "; ".join(problems))
            )

    def _unsubscribe(self, client: _Client, sub_ids: Iterable[int]) -> None:
        with self._lock:
            for sub_id in sub_ids:
                channel_id = client.subscriptions.pop(sub_id, None)
                if channel_id is not None:
                    self._rebuild_routes(channel_id)

    def _handle(self, client: _Client, text: str) -> None:
        try:
            request = P.parse_client_message(text)
        except P.ProtocolError as exc:
            client.outbox.put_control(P.status(P.STATUS_ERROR, str(exc)))
            return
        if isinstance(request, P.Subscribe):
            self._subscribe(client, request)
        elif isinstance(request, P.Unsubscribe):
            self._unsubscribe(client, request.subscription_ids)
        elif isinstance(request, P.ConnectionGraphSubscription):
            client.wants_graph = request.subscribe
            if request.subscribe:
                update = P.connection_graph_update(P.EMPTY_GRAPH, self._graph)
                if update is not None:
                    client.outbox.put_control(update)
        else:
            client.outbox.put_control(
                P.status(P.STATUS_WARNING, f"{request.op}: not supported by this bridge")
            )

    async def _serve(self, ws: ServerConnection) -> None:
        if self.send_buffer_bytes > 0:
            sock: socket.socket | None = ws.transport.get_extra_info("socket")
            if sock is not None:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, self.send_buffer_bytes)
        wake = asyncio.Event()
        loop = self._loop
        client = _Client(
            next(self._ids),
            _address(ws),
            Outbox(
                self.client_queue_depth,
                lambda: loop.call_soon_threadsafe(wake.set),
                self.control_limit,
            ),
            time.monotonic(),
        )
        client.outbox.put_control(
            P.server_info(self.name, self.session_id, [P.CAPABILITY_CONNECTION_GRAPH])
        )
        if self._channels:
            client.outbox.put_control(P.advertise(self._channels.values()))
        self._clients[client.id] = client
        self._log("info", f"client {client.id} connected from {client.address}")
        sender = asyncio.create_task(self._send(ws, client, wake))
        reason = "closed the connection"
        try:
            async for message in ws:
                if isinstance(message, bytes):
                    client.outbox.put_control(
                        P.status(P.STATUS_ERROR, "binary client messages are not supported")
                    )
                else:
                    self._handle(client, message)
        except ConnectionClosed as exc:
            reason = f"went away ({exc})"
        finally:
            sender.cancel()
            self._remove(client, client.closed_by_server or reason)

    async def _send(self, ws: ServerConnection, client: _Client, wake: asyncio.Event) -> None:
        outbox = client.outbox
        while True:
            if outbox.overflowed:
                # Channels it does not know about would follow: end it (the close
                # handshake times out on a client that reads nothing; then it is aborted).
                client.closed_by_server = (
                    f"was disconnected: more than {self.control_limit} control messages unread"
                )
                outbox.close()
                await ws.close(1008, "control messages piled up unread")
                return
            frame = outbox.take()
            if frame is None:
                await wake.wait()
                wake.clear()
                continue
            try:
                await ws.send(frame)
            except ConnectionClosed:
                return

    def _remove(self, client: _Client, reason: str) -> None:
        self._clients.pop(client.id, None)
        client.outbox.close()
        with self._lock:
            channels = set(client.subscriptions.values())
            client.subscriptions.clear()
            for channel_id in channels:
                self._rebuild_routes(channel_id)
        s = client.outbox.stats()
        self._log(
            "info",
            f"client {client.id} ({client.address}) {reason} after "
            f"{time.monotonic() - client.connected_at:.1f} s: {s.sent} messages sent, "
            f"{s.dropped} dropped; removed with its {len(channels)} subscriptions",
        )

    async def _report_drops(self) -> None:
        while True:
            await asyncio.sleep(self.drop_report_period)
            for client in list(self._clients.values()):
                s = client.outbox.stats()
                new = s.dropped - client.reported_drops
                if new > 0:
                    client.reported_drops = s.dropped
                    self._log(
                        "warning",
                        f"client {client.id} ({client.address}) reads too slowly: dropped "
                        f"{new} messages in the last {self.drop_report_period:g} s "
                        f"({s.dropped} of {s.queued} in total; at most "
                        f"{self.client_queue_depth} wait per client)",
                    )
