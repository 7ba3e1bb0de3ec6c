"""dock_foxglove.server against real WebSocket clients on loopback (no ROS graph).

The clients are the ``websockets`` library's synchronous client speaking
foxglove.websocket.v1 as its specification describes it; the server is fed from the
test's thread as the ROS executor feeds it in the bridge.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Callable, Iterator
from typing import Any

import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import ClientConnection, connect

from dock_foxglove import protocol as P
from dock_foxglove.server import BridgeServer

A = P.ChannelSpec(1, "/a", "std_msgs/msg/String", "string data\n")
B = P.ChannelSpec(2, "/b", "std_msgs/msg/String", "string data\n")


class Events:
    """What the server told the ROS side, thread-safe."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.calls: list[tuple[str, int]] = []
        self.logs: list[tuple[str, str]] = []

    def first(self, cid: int) -> None:
        with self.lock:
            self.calls.append(("first", cid))

    def last(self, cid: int) -> None:
        with self.lock:
            self.calls.append(("last", cid))

    def log(self, level: str, text: str) -> None:
        with self.lock:
            self.logs.append((level, text))


def wait_for(cond: Callable[[], bool], what: str, timeout: float = 10.0) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.01)


@pytest.fixture
def events() -> Events:
    return Events()


@pytest.fixture
def server(events: Events) -> Iterator[BridgeServer]:
    s = BridgeServer(
        name="test",
        host="127.0.0.1",
        port=0,
        client_queue_depth=8,
        on_first_subscribe=events.first,
        on_last_unsubscribe=events.last,
        log=events.log,
        drop_report_period=0.2,
        ping_interval=2.0,
        ping_timeout=2.0,
    )
    s.start()
    s.advertise([A, B])
    yield s
    s.stop()


def client(server: BridgeServer, **kwargs: Any) -> ClientConnection:
    return connect(
        server.url,
        subprotocols=[P.SUBPROTOCOL],  # type: ignore[list-item]
        open_timeout=5,
        legacy=True,  # also used without a with block
        **kwargs,
    )


def recv_json(ws: ClientConnection, op: str) -> dict[str, Any]:
    """The next text message with this op (data frames in between are skipped)."""
    while True:
        msg = ws.recv(timeout=5)
        if isinstance(msg, str) and json.loads(msg)["op"] == op:
            return json.loads(msg)


def recv_data(ws: ClientConnection) -> tuple[int, int, bytes]:
    while True:
        msg = ws.recv(timeout=5)
        if isinstance(msg, bytes):
            return P.parse_message_data(msg)


def test_handshake_advertises_the_channels(server: BridgeServer) -> None:
    with client(server) as ws:
        assert ws.subprotocol == P.SUBPROTOCOL
        info = recv_json(ws, "serverInfo")
        assert info["name"] == "test" and "connectionGraph" in info["capabilities"]
        adv = recv_json(ws, "advertise")
        assert [c["topic"] for c in adv["channels"]] == ["/a", "/b"]
        assert adv["channels"][0]["schemaEncoding"] == "ros2msg"


def test_a_client_without_the_subprotocol_is_refused(server: BridgeServer) -> None:
    with pytest.raises(InvalidStatus, match="400"):
        connect(server.url, open_timeout=5)


def test_clients_get_only_what_they_subscribed_to(server: BridgeServer, events: Events) -> None:
    with client(server) as one, client(server) as two:
        recv_json(one, "advertise")
        recv_json(two, "advertise")
        one.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 10, "channelId": 1}]}))
        two.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 20, "channelId": 2}]}))
        wait_for(lambda: sorted(events.calls) == [("first", 1), ("first", 2)], "first subscribers")
        wait_for(lambda: sum(len(c.subscriptions) for c in server.clients()) == 2, "routes")
        server.publish(1, 111, b"to-a")
        server.publish(2, 222, b"to-b")
        assert recv_data(one) == (10, 111, b"to-a")
        assert recv_data(two) == (20, 222, b"to-b")
        one.send(json.dumps({"op": "unsubscribe", "subscriptionIds": [10]}))
        wait_for(lambda: ("last", 1) in events.calls, "last unsubscribe of /a")
        server.publish(1, 333, b"nobody")
        server.publish(2, 444, b"to-b again")
        assert recv_data(two) == (20, 444, b"to-b again")
        stats = {c.id: c.stats for c in server.clients()}
        assert sorted(s.queued for s in stats.values()) == [1, 2]


def test_latched_channels_reach_later_clients(server: BridgeServer) -> None:
    server.set_latched(1, 1)
    server.publish(1, 5, b"urdf")  # before anybody subscribed
    with client(server) as ws:
        recv_json(ws, "advertise")
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 0, "channelId": 1}]}))
        assert recv_data(ws) == (0, 5, b"urdf")


def test_bad_requests_get_a_status_and_the_connection_stays(server: BridgeServer) -> None:
    with client(server) as ws:
        recv_json(ws, "advertise")
        ws.send("{nonsense")
        assert "not JSON" in recv_json(ws, "status")["message"]
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 0, "channelId": 99}]}))
        assert "no channel 99" in recv_json(ws, "status")["message"]
        ws.send(json.dumps({"op": "getParameters", "parameterNames": []}))
        assert "not supported" in recv_json(ws, "status")["message"]
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 0, "channelId": 1}]}))
        wait_for(lambda: any(c.subscriptions for c in server.clients()), "the subscription")
        server.publish(1, 9, b"still here")
        assert recv_data(ws) == (0, 9, b"still here")


def test_unadvertise_ends_subscriptions(server: BridgeServer, events: Events) -> None:
    with client(server) as ws:
        recv_json(ws, "advertise")
        ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 0, "channelId": 2}]}))
        wait_for(lambda: ("first", 2) in events.calls, "the subscription")
        server.unadvertise([2])
        assert recv_json(ws, "unadvertise")["channelIds"] == [2]
        wait_for(lambda: ("last", 2) in events.calls, "the last-unsubscribe callback")


def test_a_vanished_client_is_removed(server: BridgeServer, events: Events) -> None:
    sock = socket.create_connection(("127.0.0.1", server.port))
    ws = client(server, sock=sock)
    recv_json(ws, "advertise")
    ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 0, "channelId": 1}]}))
    wait_for(lambda: ("first", 1) in events.calls, "the subscription")
    sock.shutdown(socket.SHUT_RDWR)  # gone without a closing handshake
    sock.close()
    wait_for(lambda: not server.clients(), "the client's removal")
    wait_for(lambda: ("last", 1) in events.calls, "its subscription's end")
    assert any("removed with its 1 subscriptions" in text for _, text in events.logs)


def test_a_stalled_client_loses_counted_messages_and_blocks_nobody(
    server: BridgeServer, events: Events
) -> None:
    sock = socket.socket()
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)  # before connect: small window
    sock.connect(("127.0.0.1", server.port))
    stalled = client(server, sock=sock, max_queue=1)
    recv_json(stalled, "advertise")
    stalled.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 0, "channelId": 1}]}))
    with client(server) as reader:
        recv_json(reader, "advertise")
        reader.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": 5, "channelId": 2}]}))
        wait_for(lambda: sum(len(c.subscriptions) for c in server.clients()) == 2, "routes")
        payload = bytes(4096)
        n = 5000  # 20 MB: far beyond what the socket buffers hold
        for i in range(n):
            server.publish(1, i, payload)  # returns at once, however slow the client
        # The other client is served while the stalled one is not read.
        server.publish(2, 7, b"for the reader")
        assert recv_data(reader) == (5, 7, b"for the reader")
        (stuck,) = [c for c in server.clients() if 0 in c.subscriptions]
        assert stuck.stats.queued == n
        assert stuck.stats.waiting <= server.client_queue_depth
        s = stuck.stats
        assert s.sent + s.dropped + s.waiting == n
        assert s.dropped > n // 2  # most of 20 MB cannot have gone into the socket
        wait_for(lambda: any("reads too slowly" in t for _, t in events.logs), "a drop report")
    # The stalled client answers no ping (it reads nothing): it is removed.
    wait_for(lambda: not server.clients(), "the stalled client's removal", timeout=15)
    stalled.close()


def test_a_client_whose_control_messages_pile_up_is_disconnected(events: Events) -> None:
    s = BridgeServer(
        name="test",
        host="127.0.0.1",
        port=0,
        client_queue_depth=8,
        on_first_subscribe=events.first,
        on_last_unsubscribe=events.last,
        log=events.log,
        send_buffer_bytes=4096,
        control_limit=20,
    )
    s.start()
    try:
        sock = socket.socket()
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        sock.connect(("127.0.0.1", s.port))
        stalled = client(s, sock=sock, max_queue=1)
        recv_json(stalled, "serverInfo")
        big = P.ChannelSpec(1, "/big", "std_msgs/msg/String", "string data\n" * 2000)
        for _ in range(200):  # 200 advertise messages of 24 kB, none read
            s.advertise([big])
        wait_for(lambda: not s.clients(), "the stuck client's removal", timeout=30)
        assert any("more than 20 control messages unread" in t for _, t in events.logs)
        stalled.close()
    finally:
        s.stop()
