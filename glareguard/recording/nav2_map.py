"""Reference occupancy maps in the Nav2 map_server format (``map.yaml`` + ``map.pgm``, trinary).

The PGM's first row is the map's *top* (largest y), as map_server reads it; the grid handed around in
glareguard is row-major from the origin corner (row = y index), so rows are flipped on write and read.
Trinary values: occupied 0, free 254, unknown 205; ``free_thresh`` 0.196 keeps 205 unknown on load.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
import yaml
from PIL import Image

from glareguard.errors import InputError, RecordingError

OCCUPIED_PGM, FREE_PGM, UNKNOWN_PGM = 0, 254, 205


@dataclass(frozen=True)
class ReferenceMap:
    """``occupied`` bool (rows, cols); ``known`` bool (rows, cols) or None for fully known; row = y index,
    cell (0, 0) has its outer corner at ``origin_xy_m``."""

    occupied: npt.NDArray[np.bool_]
    origin_xy_m: tuple[float, float]
    resolution_m: float
    known: npt.NDArray[np.bool_] | None = None

    def __post_init__(self) -> None:
        occ = np.asarray(self.occupied)
        if occ.ndim != 2 or occ.dtype != np.bool_:
            raise InputError(f"ReferenceMap.occupied must be a 2-D bool array, got {occ.dtype} {occ.shape}")
        if self.known is not None and np.asarray(self.known).shape != occ.shape:
            raise InputError("ReferenceMap.known must have the shape of occupied")
        if not self.resolution_m > 0:
            raise InputError(f"ReferenceMap.resolution_m must be positive, got {self.resolution_m}")

    @property
    def free(self) -> npt.NDArray[np.bool_]:
        known = np.ones_like(self.occupied) if self.known is None else self.known
        return known & ~self.occupied


def write_map(folder: Path, ref: ReferenceMap, name: str = "map") -> None:
    """Write ``<name>.pgm`` and ``<name>.yaml`` into ``folder``."""
    img = np.full(ref.occupied.shape, FREE_PGM, np.uint8)
    if ref.known is not None:
        img[~ref.known] = UNKNOWN_PGM
    img[ref.occupied] = OCCUPIED_PGM
    Image.fromarray(img[::-1]).save(folder / f"{name}.pgm")
    meta = {
        "image": f"{name}.pgm",
        "mode": "trinary",
        "resolution": float(ref.resolution_m),
        "origin": [float(ref.origin_xy_m[0]), float(ref.origin_xy_m[1]), 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    (folder / f"{name}.yaml").write_text(yaml.safe_dump(meta, sort_keys=False), encoding="utf-8")


def read_map(yaml_path: Path) -> ReferenceMap:
    """Load a map_server map (trinary or scale thresholds applied as trinary)."""
    try:
        meta = yaml.safe_load(yaml_path.read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise RecordingError(f"cannot read map file {yaml_path}: {exc}") from exc
    try:
        image = yaml_path.parent / str(meta["image"])
        resolution = float(meta["resolution"])
        origin = (float(meta["origin"][0]), float(meta["origin"][1]))
        negate = int(meta.get("negate", 0))
        occ_t = float(meta.get("occupied_thresh", 0.65))
        free_t = float(meta.get("free_thresh", 0.196))
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise RecordingError(f"map file {yaml_path} lacks image/resolution/origin: {exc}") from exc
    try:
        with Image.open(image) as im:
            px = np.asarray(im.convert("L"), dtype=np.float64)[::-1]
    except OSError as exc:
        raise RecordingError(f"cannot read map image {image}: {exc}") from exc
    p = px / 255.0 if negate else (255.0 - px) / 255.0
    occupied = p > occ_t
    free = p < free_t
    known = occupied | free
    return ReferenceMap(
        occupied=occupied, origin_xy_m=origin, resolution_m=resolution, known=None if known.all() else known
    )
