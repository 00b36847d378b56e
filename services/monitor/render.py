"""PNG renderings of the costmap and the reliability preview for the dashboard."""

from __future__ import annotations

import io

import numpy as np
import numpy.typing as npt
from PIL import Image


def _lut() -> npt.NDArray[np.uint8]:
    """Colours of Nav2 cost codes: free white, inflation yellow->red, inscribed/lethal dark, unknown grey."""
    lut = np.zeros((256, 3), dtype=np.uint8)
    lut[0] = (255, 255, 255)
    ramp = np.linspace(0.0, 1.0, 252)
    lut[1:253, 0] = 255
    lut[1:253, 1] = np.rint(230 * (1 - ramp)).astype(np.uint8)
    lut[1:253, 2] = np.rint(120 * (1 - ramp)).astype(np.uint8)
    lut[253] = (120, 0, 120)
    lut[254] = (0, 0, 0)
    lut[255] = (150, 160, 175)
    return lut


COST_LUT = _lut()


def costmap_png(costs: npt.NDArray[np.uint8], scale: int = 2) -> bytes:
    """PNG of ``costs`` (rows = y, cols = x) flipped so +y points up, as a map is usually drawn."""
    rgb = COST_LUT[np.flipud(costs)]
    img = Image.fromarray(rgb, mode="RGB")
    if scale > 1:
        img = img.resize((img.width * scale, img.height * scale), Image.Resampling.NEAREST)
    buf = io.BytesIO()
    img.save(buf, format="PNG", optimize=False)
    return buf.getvalue()


def reliability_png(
    reliability: npt.NDArray[np.float32], tau_r: float, rgb: npt.NDArray[np.uint8] | None = None
) -> bytes:
    """PNG of a reliability map: green = reliable, red = unreliable, pixels under tau_R darkened.

    With ``rgb`` of the same (rows, cols) the colours are blended over the camera image (an overlay).
    """
    r = np.clip(np.nan_to_num(reliability), 0.0, 1.0)
    colour = np.empty((*r.shape, 3), dtype=np.float32)
    colour[..., 0] = 255 * (1 - r)
    colour[..., 1] = 255 * r
    colour[..., 2] = 40
    colour[r < tau_r] *= 0.5
    if rgb is not None and rgb.shape[:2] == r.shape:
        colour = 0.55 * rgb.astype(np.float32) + 0.45 * colour
    buf = io.BytesIO()
    Image.fromarray(np.rint(colour).astype(np.uint8), mode="RGB").save(buf, format="PNG")
    return buf.getvalue()
