"""dock_foxglove.channels and .protocol: which topics are advertised, with which schema,
and the foxglove.websocket.v1 messages (checked against the specification's field names)."""

from __future__ import annotations

import json
import struct

import pytest

from dock_bag.schema import message_definition
from dock_foxglove import protocol as P
from dock_foxglove.channels import ChannelTable, OfferedQos, in_namespace, subscription_qos

JOINT_STATE = "sensor_msgs/msg/JointState"
STRING = "std_msgs/msg/String"


def test_schema_is_the_bag_writers_definition() -> None:
    table = ChannelTable()
    change = table.update(
        {"/joint_states": [JOINT_STATE], "/robot_description": ["std_msgs/String"]}
    )
    assert [c.topic for c in change.added] == ["/joint_states", "/robot_description"]
    js = table.by_topic("/joint_states")
    assert js is not None
    assert js.schema == message_definition(JOINT_STATE).text  # nested Header, Time appended
    assert "MSG: std_msgs/Header" in js.schema and "MSG: builtin_interfaces/Time" in js.schema
    assert (js.encoding, js.schema_encoding, js.schema_name) == ("cdr", "ros2msg", JOINT_STATE)
    assert table.by_topic("/robot_description").schema_name == STRING  # normalised name


def test_topics_that_appear_and_vanish() -> None:
    table = ChannelTable()
    first = table.update({"/a": [STRING]})
    assert [c.topic for c in first.added] == ["/a"]
    assert not table.update({"/a": [STRING]})  # no change
    later = table.update({"/a": [STRING], "/b": [STRING]})
    assert [c.topic for c in later.added] == ["/b"] and not later.removed
    gone = table.update({"/b": [STRING]})
    assert [c.topic for c in gone.removed] == ["/a"]
    back = table.update({"/a": [STRING], "/b": [STRING]})
    assert back.added[0].id not in (first.added[0].id, later.added[0].id)  # ids never reused
    assert [c.topic for c in table.channels()] == ["/b", "/a"]


def test_a_type_change_readvertises_the_topic() -> None:
    table = ChannelTable()
    old = table.update({"/x": [STRING]}).added[0]
    change = table.update({"/x": [JOINT_STATE]})
    assert change.removed == [old]
    assert change.added[0].schema_name == JOINT_STATE


def test_unknown_types_are_refused_once_with_the_reason() -> None:
    table = ChannelTable()
    change = table.update({"/mystery": ["nosuch_msgs/msg/Thing"], "/a": [STRING]})
    assert [c.topic for c in change.added] == ["/a"]
    assert len(change.refused) == 1 and change.refused[0].topic == "/mystery"
    assert "nosuch_msgs" in change.refused[0].reason
    assert not table.update({"/mystery": ["nosuch_msgs/msg/Thing"], "/a": [STRING]})


def test_several_types_advertise_the_first_and_say_so_once() -> None:
    table = ChannelTable()
    change = table.update({"/x": [STRING, JOINT_STATE]})
    assert change.ambiguous == [("/x", (STRING, JOINT_STATE))]
    assert change.added[0].schema_name == STRING
    assert not table.update({"/x": [STRING, JOINT_STATE]})


@pytest.mark.parametrize(
    ("topic", "namespace", "inside"),
    [
        ("/chaser/joint_states", "/chaser", True),
        ("/chaser/joint_states", "/chaser/", True),
        ("/chaser", "/chaser", True),
        ("/chaser2/joint_states", "/chaser", False),
        ("/joint_states", "/chaser", False),
        ("/tf", "", True),
        ("/tf", "/", True),
    ],
)
def test_namespace_filter(topic: str, namespace: str, inside: bool) -> None:
    assert in_namespace(topic, namespace) is inside


def test_table_with_a_namespace_advertises_only_its_topics() -> None:
    table = ChannelTable("/chaser")
    change = table.update(
        {"/chaser/joint_states": [JOINT_STATE], "/peer/joint_states": [JOINT_STATE]}
    )
    assert [c.topic for c in change.added] == ["/chaser/joint_states"]


def test_qos_rule() -> None:
    reliable_latched = OfferedQos(reliable=True, transient_local=True, depth=1)
    best_effort = OfferedQos(reliable=False, transient_local=False, depth=5)
    deep = OfferedQos(reliable=True, transient_local=True, depth=50)
    q = subscription_qos([reliable_latched], 10)
    assert (q.reliable, q.transient_local, q.depth) == (True, True, 10)
    q = subscription_qos([reliable_latched, best_effort], 10)
    assert (q.reliable, q.transient_local, q.depth) == (False, False, 10)
    q = subscription_qos([reliable_latched, deep], 10)
    assert (q.reliable, q.transient_local, q.depth) == (True, True, 50)
    q = subscription_qos([], 10)
    assert (q.reliable, q.transient_local) == (False, False)


# ------------------------------------------------------------------ protocol
def test_server_messages_have_the_specified_fields() -> None:
    info = json.loads(P.server_info("dock", "42", [P.CAPABILITY_CONNECTION_GRAPH]))
    assert info == {
        "op": "serverInfo",
        "name": "dock",
        "capabilities": ["connectionGraph"],
        "supportedEncodings": [],
        "metadata": {},
        "sessionId": "42",
    }
    spec = P.ChannelSpec(3, "/joint_states", JOINT_STATE, "float64[] position\n")
    adv = json.loads(P.advertise([spec]))
    assert adv == {
        "op": "advertise",
        "channels": [
            {
                "id": 3,
                "topic": "/joint_states",
                "encoding": "cdr",
                "schemaName": JOINT_STATE,
                "schema": "float64[] position\n",
                "schemaEncoding": "ros2msg",
            }
        ],
    }
    assert json.loads(P.unadvertise([3, 4])) == {"op": "unadvertise", "channelIds": [3, 4]}
    assert json.loads(P.status(P.STATUS_WARNING, "slow")) == {
        "op": "status",
        "level": 1,
        "message": "slow",
    }


def test_message_data_frame_layout() -> None:
    frame = P.message_data(7, 1_700_000_000_123_456_789, b"\x00\x01cdr")
    assert frame[0] == 0x01
    assert struct.unpack_from("<IQ", frame, 1) == (7, 1_700_000_000_123_456_789)
    assert frame[13:] == b"\x00\x01cdr"
    assert P.parse_message_data(frame) == (7, 1_700_000_000_123_456_789, b"\x00\x01cdr")


def test_client_requests() -> None:
    sub = P.parse_client_message(
        '{"op":"subscribe","subscriptions":[{"id":0,"channelId":3},{"id":1,"channelId":4}]}'
    )
    assert sub == P.Subscribe(((0, 3), (1, 4)))
    assert P.parse_client_message('{"op":"unsubscribe","subscriptionIds":[1]}') == P.Unsubscribe(
        (1,)
    )
    assert P.parse_client_message('{"op":"subscribeConnectionGraph"}') == (
        P.ConnectionGraphSubscription(True)
    )
    assert P.parse_client_message('{"op":"advertise","channels":[]}') == P.Unsupported("advertise")


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("not json", "not JSON"),
        ("[1, 2]", "no 'op'"),
        ('{"op": "dance"}', "unknown op 'dance'"),
        ('{"op": "subscribe", "subscriptions": [{"id": -1, "channelId": 3}]}', "every 'id'"),
        ('{"op": "subscribe", "subscriptions": [{"id": 0}]}', "every 'channelId'"),
        ('{"op": "subscribe"}', "'subscriptions' must be a list"),
        ('{"op": "unsubscribe", "subscriptionIds": "1"}', "'subscriptionIds'"),
    ],
)
def test_bad_client_requests_say_why(text: str, reason: str) -> None:
    with pytest.raises(P.ProtocolError, match=reason):
        P.parse_client_message(text)


def test_connection_graph_update_is_a_difference() -> None:
    a = P.GraphSnapshot({"/t": ("/sim_node",)}, {"/c": ("/sim_node",)}, {"/s": ("/sim_node",)})
    assert P.connection_graph_update(a, a) is None
    first = json.loads(P.connection_graph_update(P.EMPTY_GRAPH, a) or "")
    assert first["publishedTopics"] == [{"name": "/t", "publisherIds": ["/sim_node"]}]
    assert first["subscribedTopics"] == [{"name": "/c", "subscriberIds": ["/sim_node"]}]
    assert first["advertisedServices"] == [{"name": "/s", "providerIds": ["/sim_node"]}]
    b = P.GraphSnapshot({"/t": ("/sim_node", "/x")}, {}, {})
    diff = json.loads(P.connection_graph_update(a, b) or "")
    assert diff["publishedTopics"] == [{"name": "/t", "publisherIds": ["/sim_node", "/x"]}]
    assert diff["removedTopics"] == ["/c"] and diff["removedServices"] == ["/s"]
