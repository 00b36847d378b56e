"""Frame providers that replay bags and glareguard MCAP recordings into the source service.

Both follow ``services.source.frames.FrameProvider`` (``intrinsics``, ``next()``, ``close()``):

- ``BagProvider``: a rosbag2 directory or plain MCAP with depth, colour, CameraInfo and TF, read
  directly (no import step) through ``glareguard.interop.bags``;
- ``McapReplayProvider``: the ``RgbdFrame`` messages of an MCAP file written by ``glareguard record``,
  so a recorded run replays exactly as it went over the bus.
"""

from __future__ import annotations

from collections.abc import Generator
from pathlib import Path

import numpy as np

from glareguard.camera import Intrinsics
from glareguard.errors import RecordingError
from glareguard.interop.bags import BagPlan, BagReader, intrinsics_of, iter_frames, plan_import
from glareguard.interop.busmcap import BUS_ENCODING, iter_bus_messages
from glareguard.schemas import codec
from glareguard.schemas.messages import RgbdFrame
from glareguard.services.source.frames import SourceFrame


def is_bag(path: Path) -> bool:
    """A rosbag2 directory (has metadata.yaml) or a ``.mcap`` file."""
    p = Path(path)
    return (p.is_dir() and (p / "metadata.yaml").exists()) or (p.is_file() and p.suffix == ".mcap")


def has_bus_messages(path: Path) -> bool:
    """True if an MCAP file has glareguard ``RgbdFrame`` channels (written by ``glareguard record``).

    Reads only the summary section when the file has one, so a large rosbag is not scanned.
    """
    from mcap.reader import make_reader

    try:
        with Path(path).open("rb") as fh:
            summary = make_reader(fh).get_summary()
    except Exception as exc:
        raise RecordingError(f"{path} is not a readable MCAP file: {exc}") from exc
    if summary is None:
        return any(key.endswith("/rgbd") for key, _, _ in iter_bus_messages(path))
    return any(
        ch.message_encoding == BUS_ENCODING and ch.topic.endswith("/rgbd") for ch in summary.channels.values()
    )


def source_kind(path: Path) -> str:
    """The source-service kind that replays ``path``: ``recording`` (TUM folder), ``bag`` or ``mcap``.

    An MCAP file with glareguard wire messages (``glareguard record``) is ``mcap``; any other MCAP file
    or a rosbag2 directory is ``bag``.
    """
    p = Path(path)
    if p.is_dir() and (p / "depth.txt").is_file():
        return "recording"
    if is_bag(p):
        return "mcap" if p.is_file() and has_bus_messages(p) else "bag"
    raise RecordingError(
        f"{p} is neither a TUM recording (depth.txt), a rosbag2 directory (metadata.yaml) nor an .mcap file"
    )


class BagProvider:
    """Replay a bag's synchronised RGB-D frames with TF poses; ``loop`` starts again at the end."""

    def __init__(self, path: Path, loop: bool = False, **plan_kwargs: object) -> None:
        self._reader: BagReader
        self._plan: BagPlan
        self._reader, self._plan = plan_import(Path(path), **plan_kwargs)  # type: ignore[arg-type]
        self.intrinsics: Intrinsics = intrinsics_of(self._plan.camera)
        self.loop = loop
        self._it = iter_frames(self._reader, self._plan)
        self._offset_s = 0.0
        self._first_s = self._plan.pairs[0][0] / 1e9
        self._last_s = self._plan.pairs[-1][0] / 1e9

    def next(self) -> SourceFrame | None:
        frame = next(self._it, None)
        if frame is None:
            if not self.loop:
                return None
            step = (self._last_s - self._first_s) / max(1, len(self._plan.pairs) - 1) or 1.0
            self._offset_s += self._last_s - self._first_s + step
            self._it = iter_frames(self._reader, self._plan)
            frame = next(self._it, None)
            if frame is None:
                return None
        return SourceFrame(
            depth_m=frame.depth_m,
            T_world_camera=frame.T_world_camera,
            rgb=frame.rgb,
            media_time_s=frame.stamp_ns / 1e9 + self._offset_s,
        )

    def close(self) -> None:
        self._it = iter(())  # dropping the pass generator closes its bag reader


class McapReplayProvider:
    """Replay the ``RgbdFrame`` messages (key ``glareguard/<robot>/rgbd``) of a glareguard MCAP file."""

    def __init__(self, path: Path, robot_id: str | None = None) -> None:
        self.path = Path(path)
        self._robot = robot_id
        self._it = self._frames()
        first = next(self._it, None)
        if first is None:
            who = f"robot {robot_id!r}" if robot_id else "any robot"
            raise RecordingError(
                f"{self.path} has no RgbdFrame messages of {who} (was it written by glareguard record?)"
            )
        self._pending: RgbdFrame | None = first
        self.intrinsics: Intrinsics = first.intrinsics()

    def _frames(self) -> Generator[RgbdFrame, None, None]:
        for key, _, payload in iter_bus_messages(self.path):
            parts = key.split("/")
            if len(parts) == 3 and parts[2] == "rgbd" and (self._robot is None or parts[1] == self._robot):
                yield codec.decode(payload, RgbdFrame)

    def next(self) -> SourceFrame | None:
        msg, self._pending = (
            (self._pending, None) if self._pending is not None else (next(self._it, None), None)
        )
        if msg is None:
            return None
        # a rig's recording interleaves its cameras: each frame keeps its camera, model and uint16 depth
        return SourceFrame(
            depth_m=msg.depth_m(),
            T_world_camera=msg.T_world_camera,
            rgb=msg.rgb,
            media_time_s=msg.header.stamp_ns / 1e9,
            camera_id=msg.camera_id,
            depth_units=msg.depth if msg.depth.dtype == np.uint16 else None,
            intrinsics=msg.intrinsics(),
        )

    def close(self) -> None:
        self._it.close()
