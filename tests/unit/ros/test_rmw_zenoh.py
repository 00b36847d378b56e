"""rmw_zenoh names and attachments, checked against zenoh.ext's own serialiser and rmw_zenoh's examples."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st
from zenoh import ZBytes
from zenoh.ext import Int64, z_deserialize, z_serialize

from glareguard.errors import InputError, SchemaError
from glareguard.ros import rmw_zenoh as rz

GRID_HASH = "RIHS01_8d348150c12913a31ee0ec170fbf25089e4745d17035792a1ba94d6f0bc0cfc7"
GID = bytes(range(16))


def test_jazzy_attachment_is_zenoh_ext_tuple() -> None:
    att = rz.Attachment(sequence_number=1, source_timestamp_ns=1_700_000_000_123_456_789, source_gid=GID)
    ours = rz.encode_attachment(att)
    assert ours == z_serialize((Int64(1), Int64(1_700_000_000_123_456_789), GID)).to_bytes()
    assert len(ours) == 33 and ours[16] == 16  # LEB128 length of the gid sequence
    assert rz.decode_attachment(ours) == att


def test_keyed_attachment_is_zenoh_ext_tuple() -> None:
    att = rz.Attachment(sequence_number=7, source_timestamp_ns=42, source_gid=GID)
    ours = rz.encode_attachment(att, rz.AttachmentFormat.KEYED)
    theirs = z_serialize(("sequence_number", Int64(7), "source_timestamp", Int64(42), "source_gid", GID))
    assert ours == theirs.to_bytes()
    assert rz.decode_attachment(ours, rz.AttachmentFormat.KEYED) == att


@given(
    seq=st.integers(-(2**63), 2**63 - 1),
    ts=st.integers(-(2**63), 2**63 - 1),
    gid=st.binary(min_size=16, max_size=16),
)
def test_attachment_roundtrips_through_zenoh_ext(seq: int, ts: int, gid: bytes) -> None:
    raw = rz.encode_attachment(rz.Attachment(seq, ts, gid))
    got = z_deserialize(tuple[Int64, Int64, bytes], ZBytes(raw))
    assert (int(got[0]), int(got[1]), got[2]) == (seq, ts, gid)


def test_formats_reject_each_other_and_garbage() -> None:
    att = rz.Attachment(1, 2, GID)
    with pytest.raises(SchemaError):
        rz.decode_attachment(rz.encode_attachment(att, rz.AttachmentFormat.KEYED), rz.AttachmentFormat.JAZZY)
    with pytest.raises(SchemaError):
        rz.decode_attachment(rz.encode_attachment(att), rz.AttachmentFormat.KEYED)
    with pytest.raises(SchemaError, match="truncated"):
        rz.decode_attachment(rz.encode_attachment(att)[:-1])
    with pytest.raises(SchemaError, match="gid"):
        rz.decode_attachment(z_serialize((Int64(1), Int64(2), bytes(24))).to_bytes())
    with pytest.raises(SchemaError, match="trailing"):
        rz.decode_attachment(rz.encode_attachment(att) + b"\x00")
    with pytest.raises(InputError):
        rz.Attachment(1, 2, bytes(24))
    with pytest.raises(InputError):
        rz.Attachment(2**63, 2, GID)


def test_topic_key_matches_rmw_zenoh_example() -> None:
    key = rz.topic_key(0, "/costmap", "nav_msgs/msg/OccupancyGrid", GRID_HASH)
    assert key == f"0/costmap/nav_msgs::msg::dds_::OccupancyGrid_/{GRID_HASH}"
    assert rz.topic_key(3, "/robot1/costmap", "nav_msgs/msg/OccupancyGrid", rz.HUMBLE_TYPE_HASH) == (
        "3/robot1/costmap/nav_msgs::msg::dds_::OccupancyGrid_/TypeHashNotSupported"
    )
    parsed = rz.parse_topic_key(key)
    assert parsed == rz.ParsedTopicKey(0, "/costmap", "nav_msgs::msg::dds_::OccupancyGrid_", GRID_HASH)


@pytest.mark.parametrize(
    "key",
    [
        "costmap/nav_msgs::msg::dds_::OccupancyGrid_/" + GRID_HASH,  # no domain
        "x/costmap/nav_msgs::msg::dds_::OccupancyGrid_/" + GRID_HASH,
        "0/costmap/nav_msgs/msg/OccupancyGrid/" + GRID_HASH,  # ROS type name, not the dds one
        "0/costmap/nav_msgs::msg::dds_::OccupancyGrid_/RIHS01_abc",
        "0/costmap/nav_msgs::msg::dds_::OccupancyGrid_",
    ],
)
def test_parse_rejects(key: str) -> None:
    with pytest.raises(SchemaError):
        rz.parse_topic_key(key)


def test_bad_names() -> None:
    with pytest.raises(InputError):
        rz.topic_key(233, "/costmap", "nav_msgs/msg/OccupancyGrid", GRID_HASH)
    with pytest.raises(InputError):
        rz.topic_key(0, "costmap", "nav_msgs/msg/OccupancyGrid", GRID_HASH)
    with pytest.raises(InputError):
        rz.topic_key(0, "/costmap", "nav_msgs/OccupancyGrid", GRID_HASH)
    with pytest.raises(InputError):
        rz.topic_key(0, "/costmap", "nav_msgs/msg/OccupancyGrid", "RIHS01_00")
    for name in ("1abc", "a//b", "a/", "~/x", "a-b"):
        with pytest.raises(InputError):
            rz.fully_qualified_name(name, "/")


def test_name_resolution() -> None:
    assert rz.fully_qualified_name("costmap", "/") == "/costmap"
    assert rz.fully_qualified_name("glareguard/costmap", "/robot1") == "/robot1/glareguard/costmap"
    assert rz.fully_qualified_name("/speed_limit", "/robot1") == "/speed_limit"


def test_liveliness_tokens_match_rmw_zenoh_layout() -> None:
    # rmw_zenoh's design doc: a talker with default QoS except depth 7 announces
    # @ros2_lv/0/<zid>/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/RIHS01_.../::,7:,:,:,,
    node = rz.NodeIdentity(domain_id=0, zid="8b20917502ee955ac4476e0266340d5c", node_name="talker")
    h = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    token = rz.publisher_token(node, 10, "/chatter", "std_msgs/msg/String", h, rz.QoS(depth=7))
    assert token == (
        "@ros2_lv/0/8b20917502ee955ac4476e0266340d5c/0/10/MP/%/%/talker/%chatter/"
        f"std_msgs::msg::dds_::String_/{h}/::,7:,:,:,,"
    )
    assert rz.node_token(node) == "@ros2_lv/0/8b20917502ee955ac4476e0266340d5c/0/0/NN/%/%/talker"
    ns = rz.NodeIdentity(domain_id=1, zid="ab", node_name="gg", namespace="/robot1")
    assert rz.node_token(ns) == "@ros2_lv/1/ab/0/0/NN/%/%robot1/gg"


def test_qos_strings() -> None:
    # TRANSIENT_LOCAL (1), depth 1: what Nav2's map subscribers ask for.
    assert rz.MAP_QOS.to_keyexpr() == ":1:,1:,:,:,,"
    assert rz.QoS(reliability=rz.Reliability.BEST_EFFORT, depth=42).to_keyexpr() == "2::,:,:,:,,"


def test_gid_is_stable_16_bytes() -> None:
    a, b = rz.entity_gid("@ros2_lv/0/x/0/1/MP"), rz.entity_gid("@ros2_lv/0/x/0/2/MP")
    assert len(a) == 16 and a == rz.entity_gid("@ros2_lv/0/x/0/1/MP") and a != b
