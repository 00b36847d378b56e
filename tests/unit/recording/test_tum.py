from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from PIL import Image

from glareguard.camera import Intrinsics
from glareguard.errors import InputError, RecordingError
from glareguard.recording import (
    RecordingFrame,
    ReferenceMap,
    read_map,
    read_recording,
    write_map,
    write_recording,
)
from glareguard.recording.tum import matrix_to_tum, tum_to_matrix

K = Intrinsics(width=8, height=6, fx=5.0, fy=5.0, cx=4.0, cy=3.0, depth_scale=1000.0)
# the shared data folder beside the repository (../shared seen from its root)
REAL = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "real" / "cleargrasp-d435"


def _pose(yaw: float, x: float) -> np.ndarray:
    t = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    t[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    t[0, 3] = x
    return t


def _frames(n: int, rng: np.random.Generator) -> list[RecordingFrame]:
    out = []
    for i in range(n):
        depth = rng.uniform(0.2, 9.0, K.shape).astype(np.float32)
        depth[0, 0] = 0.0
        out.append(
            RecordingFrame(
                timestamp=i / 30.0,
                rgb=rng.integers(0, 256, (*K.shape, 3), dtype=np.uint8),
                depth_m=depth,
                depth_gt_m=(depth + 0.01).astype(np.float32),
                T_world_camera=_pose(0.3 * i, 0.1 * i),
            )
        )
    return out


def test_round_trip(tmp_path: Path) -> None:
    frames = _frames(3, np.random.default_rng(0))
    occ = np.zeros((4, 5), bool)
    occ[0, 1] = occ[3, 4] = True
    ref = ReferenceMap(occupied=occ, origin_xy_m=(-1.0, 2.0), resolution_m=0.05)
    path = write_recording(tmp_path / "rec", K, frames, reference_map=ref, info={"scene": "corridor"})
    for name in (
        "rgb.txt",
        "depth.txt",
        "groundtruth.txt",
        "camera.yaml",
        "map.yaml",
        "map.pgm",
        "rgb",
        "depth",
        "depth_gt",
    ):
        assert (path / name).exists(), name
    assert not list(tmp_path.glob(".rec.partial-*"))
    rec = read_recording(path)
    assert len(rec) == 3
    assert rec.intrinsics == K
    assert rec.info == {"scene": "corridor"}
    for i, f in enumerate(frames):
        g = rec.frame(i)
        assert g.timestamp == pytest.approx(f.timestamp, abs=1e-6)
        assert g.rgb is not None and np.array_equal(g.rgb, f.rgb)
        # uint16 millimetres: within half a millimetre.
        assert np.allclose(g.depth_m, f.depth_m, atol=5e-4)
        assert g.depth_m[0, 0] == 0.0
        assert g.depth_gt_m is not None and np.allclose(g.depth_gt_m, f.depth_gt_m, atol=5e-4)
        assert g.T_world_camera is not None and np.allclose(g.T_world_camera, f.T_world_camera, atol=1e-6)
    assert rec.reference_map is not None
    assert np.array_equal(rec.reference_map.occupied, occ)
    assert rec.reference_map.origin_xy_m == (-1.0, 2.0)
    assert rec.frame(-1).timestamp == pytest.approx(2 / 30.0, abs=1e-6)
    with pytest.raises(InputError):
        rec.frame(3)


def test_depth_only_recording(tmp_path: Path) -> None:
    frames = [RecordingFrame(timestamp=0.5, rgb=None, depth_m=np.ones(K.shape, np.float32))]
    rec = read_recording(write_recording(tmp_path / "d", K, frames))
    f = rec.frame(0)
    assert f.rgb is None and f.depth_gt_m is None and f.T_world_camera is None
    assert not rec.has_poses and not rec.has_depth_gt and rec.reference_map is None


def test_map_pgm_rows_are_flipped_and_trinary(tmp_path: Path) -> None:
    occ = np.zeros((3, 2), bool)
    occ[0, 0] = True  # row 0 = lowest y: the PGM's last row
    known = np.ones((3, 2), bool)
    known[2, 1] = False
    write_map(tmp_path, ReferenceMap(occupied=occ, origin_xy_m=(0.0, 0.0), resolution_m=0.1, known=known))
    img = np.asarray(Image.open(tmp_path / "map.pgm"))
    assert img.tolist() == [[254, 205], [254, 254], [0, 254]]
    back = read_map(tmp_path / "map.yaml")
    assert np.array_equal(back.occupied, occ)
    assert back.known is not None and np.array_equal(back.known, known)


def test_existing_folder_refused(tmp_path: Path) -> None:
    (tmp_path / "rec").mkdir()
    (tmp_path / "rec" / "keep.txt").write_text("x")
    with pytest.raises(RecordingError, match="already exists"):
        write_recording(tmp_path / "rec", K, _frames(1, np.random.default_rng(1)))
    assert (tmp_path / "rec" / "keep.txt").exists()
    write_recording(tmp_path / "rec", K, _frames(1, np.random.default_rng(1)), overwrite=True)
    assert not (tmp_path / "rec" / "keep.txt").exists()


def test_failure_midway_leaves_nothing(tmp_path: Path) -> None:
    frames = _frames(2, np.random.default_rng(2))
    bad = RecordingFrame(
        timestamp=1.0,
        rgb=frames[0].rgb,
        depth_m=np.full(K.shape, np.nan, np.float32),
        depth_gt_m=frames[0].depth_gt_m,
        T_world_camera=np.eye(4),
    )
    with pytest.raises(InputError, match="frame 2 depth_m"):
        write_recording(tmp_path / "rec", K, [*frames, bad])
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    ("frame", "message"),
    [
        (RecordingFrame(0.0, None, np.ones((6, 9), np.float32)), "shape"),
        (RecordingFrame(0.0, None, np.ones(K.shape, np.uint16)), "float"),
        (RecordingFrame(0.0, None, -np.ones(K.shape, np.float32)), "negative"),
        (RecordingFrame(0.0, np.zeros((6, 8), np.uint8), np.ones(K.shape, np.float32)), "rgb"),
        (RecordingFrame(0.0, None, np.ones(K.shape, np.float32), T_world_camera=np.eye(3)), "T_world_camera"),
    ],
)
def test_bad_frames(tmp_path: Path, frame: RecordingFrame, message: str) -> None:
    with pytest.raises(InputError, match=message):
        write_recording(tmp_path / "rec", K, [frame])
    assert not (tmp_path / "rec").exists()


def test_inconsistent_layout_and_timestamps(tmp_path: Path) -> None:
    a = RecordingFrame(0.0, None, np.ones(K.shape, np.float32))
    b = RecordingFrame(1.0, np.zeros((*K.shape, 3), np.uint8), np.ones(K.shape, np.float32))
    with pytest.raises(InputError, match="frame 1"):
        write_recording(tmp_path / "r1", K, [a, b])
    with pytest.raises(InputError, match="increasing"):
        write_recording(tmp_path / "r2", K, [a, a])
    with pytest.raises(InputError, match="at least one"):
        write_recording(tmp_path / "r3", K, [])


def test_unwritable_output(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(RecordingError, match="cannot write"):
        write_recording(blocker / "rec", K, _frames(1, np.random.default_rng(3)))


def _written(tmp_path: Path) -> Path:
    return write_recording(tmp_path / "rec", K, _frames(2, np.random.default_rng(4)))


def test_reader_missing_files(tmp_path: Path) -> None:
    rec = _written(tmp_path)
    (rec / "depth" / "000001.png").unlink()
    with pytest.raises(RecordingError, match="000001.png"):
        read_recording(rec)
    with pytest.raises(RecordingError, match="does not exist"):
        read_recording(tmp_path / "nothing")


def test_reader_missing_lists(tmp_path: Path) -> None:
    rec = _written(tmp_path)
    (rec / "camera.yaml").unlink()
    with pytest.raises(RecordingError, match="camera.yaml"):
        read_recording(rec)


def test_reader_mismatched_lists(tmp_path: Path) -> None:
    rec = _written(tmp_path)
    (rec / "rgb.txt").write_text("0.000000 rgb/000000.png\n")
    with pytest.raises(RecordingError, match=r"rgb\.txt does not match"):
        read_recording(rec)
    (rec / "rgb.txt").write_text("0.0 rgb/000000.png extra\n")
    with pytest.raises(RecordingError, match=r"rgb\.txt:1"):
        read_recording(rec)


def test_reader_rejects_8bit_depth(tmp_path: Path) -> None:
    rec = _written(tmp_path)
    Image.fromarray(np.zeros(K.shape, np.uint8)).save(rec / "depth" / "000000.png")
    with pytest.raises(RecordingError, match=r"000000\.png is L, not a 16-bit PNG"):
        read_recording(rec)


def test_reader_accepts_depth_ref(tmp_path: Path) -> None:
    rec = _written(tmp_path)
    (rec / "depth_gt").rename(rec / "depth_ref")
    r = read_recording(rec)
    assert r.has_depth_gt and r.frame(0).depth_gt_m is not None


@pytest.mark.skipif(not REAL.is_dir(), reason="real ClearGrasp D435 frames not present")
def test_reads_real_cleargrasp_frames() -> None:
    rec = read_recording(REAL)
    assert len(rec) == 4
    assert rec.intrinsics.shape == (720, 1280)
    f = rec.frame(1)
    assert f.rgb is not None and f.rgb.shape == (720, 1280, 3)
    assert f.depth_m.dtype == np.float32 and 0.3 < float(f.depth_m.max()) < 2.0
    assert f.depth_gt_m is not None and f.T_world_camera is None


@settings(max_examples=40, deadline=None)
@given(
    st.floats(-np.pi, np.pi),
    st.floats(-1.5, 1.5),
    st.floats(-np.pi, np.pi),
    st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(-5, 5)),
)
def test_quaternion_round_trip(yaw: float, pitch: float, roll: float, t: tuple[float, float, float]) -> None:
    cz, sz, cy, sy, cx, sx = (
        np.cos(yaw),
        np.sin(yaw),
        np.cos(pitch),
        np.sin(pitch),
        np.cos(roll),
        np.sin(roll),
    )
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    m = np.eye(4)
    m[:3, :3] = rz @ ry @ rx
    m[:3, 3] = t
    back = tum_to_matrix(*matrix_to_tum(m))
    assert np.allclose(back, m, atol=1e-9)
