"""Range-scaled depth uncertainty sigma(d) after the D435 RMS error model.

Active stereo measures disparity; a disparity error of ``subpixel`` pixels becomes a depth error
``sigma_z = d^2 * subpixel / (f * B)`` (Intel's D400 depth RMS error formula, f the focal length in
pixels of the depth stream, B the stereo baseline, 50 mm on the D435). A constant floor models
quantisation and calibration residue at short range. With the defaults (f = 426 px at 848x480,
subpixel 0.08, floor 5 mm): 1 m -> 8.8 mm, 2 m -> 20 mm, 4 m -> 65 mm, 8 m -> 245 mm.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel, ConfigDict, Field


class SigmaModel(BaseModel):
    """Parameters of sigma(d) = d^2 * subpixel / (focal_px * baseline_m) + floor_m."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    focal_px: float = Field(default=426.0, gt=0, description="depth-stream focal length (848x480 D435)")
    baseline_m: float = Field(default=0.05, gt=0, description="D435 stereo baseline")
    subpixel: float = Field(default=0.08, gt=0, description="RMS disparity error in pixels")
    floor_m: float = Field(default=0.005, ge=0, description="constant error floor")

    def __call__(self, depth_m: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        """sigma(d) in metres for a depth array (any shape); zero depth gives the floor."""
        d = np.asarray(depth_m, dtype=np.float32)
        k = np.float32(self.subpixel / (self.focal_px * self.baseline_m))
        return (d * d * k + np.float32(self.floor_m)).astype(np.float32)
