"""RIHS01 type hashes (rosbags' REP-2011 hasher via glareguard.ros.messages) against ros2-pyterfaces and a known value."""

from __future__ import annotations

import pytest
from ros2_pyterfaces.core import hash_rihs01
from ros2_pyterfaces.core.builtin_interfaces.msg import Time
from ros2_pyterfaces.core.geometry_msgs.msg import Pose
from ros2_pyterfaces.core.nav_msgs.msg import MapMetaData, OccupancyGrid
from ros2_pyterfaces.core.std_msgs.msg import Header

from glareguard.errors import SchemaError
from glareguard.ros.messages import type_hash

# The hash rmw_zenoh puts into the OccupancyGrid data key (docs/design.md section 5, seen on a Jazzy network).
KNOWN_OCCUPANCY_GRID = "RIHS01_8d348150c12913a31ee0ec170fbf25089e4745d17035792a1ba94d6f0bc0cfc7"

# nav2_msgs is not in ros2-pyterfaces' common_interfaces; its .msg (Humble..Rolling) is
#   std_msgs/Header header / bool percentage / float64 speed_limit
SPEED_LIMIT_SCHEMA = {
    "__typename": "nav2_msgs/msg/SpeedLimit",
    "header": Header,
    "percentage": "bool",
    "speed_limit": "float64",
}


def test_occupancy_grid_matches_known_hash() -> None:
    assert type_hash("nav_msgs/msg/OccupancyGrid") == KNOWN_OCCUPANCY_GRID


@pytest.mark.parametrize(
    ("name", "schema"),
    [
        ("nav_msgs/msg/OccupancyGrid", OccupancyGrid),
        ("nav_msgs/msg/MapMetaData", MapMetaData),
        ("std_msgs/msg/Header", Header),
        ("geometry_msgs/msg/Pose", Pose),
        ("builtin_interfaces/msg/Time", Time),
        ("nav2_msgs/msg/SpeedLimit", SPEED_LIMIT_SCHEMA),
    ],
)
def test_matches_ros2_pyterfaces(name: str, schema: dict[str, object]) -> None:
    assert type_hash(name) == hash_rihs01(schema)  # type: ignore[arg-type]


def test_unknown_type() -> None:
    with pytest.raises(SchemaError, match="no message definition"):
        type_hash("nav_msgs/msg/Nope")
