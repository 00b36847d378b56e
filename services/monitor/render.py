"""PNG renderings of the costmap and the reliability preview for the dashboard (pure: numpy/PIL in,
PNG bytes out).

``costmap_png`` draws the Nav2 costs with +y up; given a ``MapInfo`` it adds a header with the frame,
resolution and method, the robot's position and heading (a triangle), a legend of the colours, a scale
bar with its length, and, for a map fused without the reliability gate, a red "UNGATED" marking.
"""

from __future__ import annotations

import io
import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt
from PIL import Image, ImageDraw, ImageFont

from glareguard.schemas.costcodes import (
    FREE_SPACE,
    INSCRIBED_INFLATED_OBSTACLE,
    LETHAL_OBSTACLE,
    NO_INFORMATION,
)

FREE, INSCRIBED, LETHAL, UNKNOWN = FREE_SPACE, INSCRIBED_INFLATED_OBSTACLE, LETHAL_OBSTACLE, NO_INFORMATION
INFLATED_SAMPLE = 128  # the legend's inflated swatch shows the ramp 1..252; this is its middle

HEADER_PX = 24
"""Height of the header bar above the map."""
PANEL_PX = 170
"""Width of the legend panel right of the map."""
MIN_MAP_PX = 200
"""The map column is at least this wide (a small map is drawn at its top left)."""
ROBOT_RGB = (0, 110, 255)
UNGATED_RGB = (198, 40, 40)
PANEL_RGB = (240, 242, 245)
HEADER_RGB = (38, 50, 56)
TEXT_RGB = (20, 20, 20)
ROBOT_LEN_PX = 18
"""Distance from the robot's position to the marker's tip; the back edge is half of it behind."""
SCALE_LENGTHS_M = (0.05, 0.1, 0.2, 0.25, 0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0)


def _lut() -> npt.NDArray[np.uint8]:
    """Colours of Nav2 cost codes: free white, inflation yellow->red, inscribed/lethal dark, unknown grey."""
    lut = np.zeros((256, 3), dtype=np.uint8)
    lut[FREE] = (255, 255, 255)
    ramp = np.linspace(0.0, 1.0, 252)
    lut[1:253, 0] = 255
    lut[1:253, 1] = np.rint(230 * (1 - ramp)).astype(np.uint8)
    lut[1:253, 2] = np.rint(120 * (1 - ramp)).astype(np.uint8)
    lut[INSCRIBED] = (120, 0, 120)
    lut[LETHAL] = (0, 0, 0)
    lut[UNKNOWN] = (150, 160, 175)
    return lut


COST_LUT = _lut()
LEGEND: tuple[tuple[str, int], ...] = (
    ("free", FREE),
    ("inflated (1-252)", INFLATED_SAMPLE),
    ("inscribed (253)", INSCRIBED),
    ("lethal (254)", LETHAL),
    ("unknown (255)", UNKNOWN),
)
"""Legend rows: label and the cost code whose colour the swatch shows."""


@dataclass(frozen=True)
class MapInfo:
    """What the annotated rendering needs to know about the map (the ``Costmap`` fields)."""

    resolution_m: float
    origin_xy_m: tuple[float, float]
    frame_id: str = "world"
    robot_pose: tuple[float, float, float] | None = None
    gated: bool = True
    method: str = ""


@dataclass(frozen=True)
class Layout:
    """Where things are in the annotated image (pixels, x right, y down)."""

    width: int
    height: int
    map_x0: int
    map_y0: int
    map_w: int
    map_h: int
    panel_x0: int
    legend_y0: int
    row_px: int
    swatch_px: int


def layout(rows: int, cols: int, scale: int) -> Layout:
    map_w, map_h = cols * scale, rows * scale
    column = max(map_w, MIN_MAP_PX)
    row_px, legend_y0 = 20, HEADER_PX + 30
    panel_h = legend_y0 - HEADER_PX + row_px * (len(LEGEND) + 1) + 130
    return Layout(
        width=column + PANEL_PX,
        height=HEADER_PX + max(map_h, panel_h),
        map_x0=0,
        map_y0=HEADER_PX,
        map_w=map_w,
        map_h=map_h,
        panel_x0=column,
        legend_y0=legend_y0,
        row_px=row_px,
        swatch_px=14,
    )


def world_to_px(
    xy: tuple[float, float], rows: int, scale: int, info: MapInfo, lay: Layout
) -> tuple[float, float]:
    """Image position of world point ``xy`` (+y up: the top image row is the map's highest y)."""
    col = (xy[0] - info.origin_xy_m[0]) / info.resolution_m
    row = (xy[1] - info.origin_xy_m[1]) / info.resolution_m
    return lay.map_x0 + col * scale, lay.map_y0 + (rows - row) * scale


@lru_cache(maxsize=8)
def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """PIL's built-in default font at ``size`` px (no font file needed)."""
    try:
        return ImageFont.load_default(size=size)
    except (TypeError, OSError, ImportError):  # a Pillow without FreeType: the fixed bitmap font
        return ImageFont.load_default()


def scale_bar_m(resolution_m: float, scale: int, max_px: float) -> float:
    """The longest round length whose bar fits in ``max_px`` (the shortest one if none fits)."""
    px_per_m = scale / resolution_m
    fits = [m for m in SCALE_LENGTHS_M if m * px_per_m <= max_px]
    return fits[-1] if fits else SCALE_LENGTHS_M[0]


def _length_label(m: float) -> str:
    return f"{m:g} m" if m >= 1 else f"{m * 100:g} cm"


def _map_image(costs: npt.NDArray[np.uint8], scale: int) -> Image.Image:
    img = Image.fromarray(COST_LUT[np.flipud(costs)], mode="RGB")
    if scale > 1:
        img = img.resize((img.width * scale, img.height * scale), Image.Resampling.NEAREST)
    return img


def _png(img: Image.Image) -> bytes:
    buf = io.BytesIO()
    img.save(buf, format="PNG", optimize=False)
    return buf.getvalue()


def _robot_triangle(x: float, y: float, yaw: float) -> list[tuple[float, float]]:
    """Tip ``ROBOT_LEN_PX`` ahead of (x, y) along ``yaw`` (world, from +x towards +y; image y is down),
    back corners half of that behind, so the triangle's centroid is the robot's position."""
    hx, hy = math.cos(yaw), -math.sin(yaw)  # heading in image axes
    nx, ny = -hy, hx
    length = ROBOT_LEN_PX
    tip = (x + length * hx, y + length * hy)
    bx, by = x - 0.5 * length * hx, y - 0.5 * length * hy
    half = 0.5 * length
    return [tip, (bx + half * nx, by + half * ny), (bx - half * nx, by - half * ny)]


def costmap_png(costs: npt.NDArray[np.uint8], scale: int = 2, info: MapInfo | None = None) -> bytes:
    """PNG of ``costs`` (rows = y, cols = x) flipped so +y points up, as a map is usually drawn.

    Without ``info`` it is the bare map (``scale`` pixels per cell); with it, the annotated image of
    ``layout()``: header, map with the robot marker, legend, scale bar, and UNGATED when not gated.
    """
    if info is None:
        return _png(_map_image(costs, scale))
    rows, cols = (int(n) for n in costs.shape)
    lay = layout(rows, cols, scale)
    canvas = Image.new("RGB", (lay.width, lay.height), PANEL_RGB)
    draw = ImageDraw.Draw(canvas)
    small, bold, big = _font(12), _font(14), _font(max(18, min(48, lay.map_w // 8)))

    # map, with the robot drawn on it (clipped to the map)
    mapimg = _map_image(costs, scale)
    mdraw = ImageDraw.Draw(mapimg)
    on_map = False
    if info.robot_pose is not None:
        x, y = world_to_px(info.robot_pose[:2], rows, scale, info, lay)
        x, y = x - lay.map_x0, y - lay.map_y0
        on_map = 0 <= x < lay.map_w and 0 <= y < lay.map_h
        mdraw.polygon(
            _robot_triangle(x, y, info.robot_pose[2]), fill=ROBOT_RGB, outline=(255, 255, 255), width=2
        )
    if not info.gated:
        w = max(2, min(6, lay.map_w // 60))
        mdraw.rectangle((0, 0, lay.map_w - 1, lay.map_h - 1), outline=UNGATED_RGB, width=w)
        text = "UNGATED"
        box = mdraw.textbbox((0, 0), text, font=big, stroke_width=2)
        tw, th = box[2] - box[0], box[3] - box[1]
        if tw < lay.map_w and th < lay.map_h:
            mdraw.text(
                ((lay.map_w - tw) / 2 - box[0], max(w + 2, lay.map_h // 12) - box[1]),  # top centre
                text,
                font=big,
                fill=UNGATED_RGB,
                stroke_width=2,
                stroke_fill=(255, 255, 255),
            )
    canvas.paste(mapimg, (lay.map_x0, lay.map_y0))

    # header: frame, resolution, method; red and saying so when ungated
    draw.rectangle((0, 0, lay.width - 1, HEADER_PX - 1), fill=HEADER_RGB if info.gated else UNGATED_RGB)
    head = f"frame {info.frame_id}  |  {info.resolution_m:g} m/cell  |  {info.method or 'method ?'}"
    if not info.gated:
        head = f"UNGATED: no reliability gate  |  {head}"
    draw.text((6, 5), head, font=bold, fill=(255, 255, 255))

    # legend
    px, py = lay.panel_x0 + 10, lay.legend_y0
    draw.text((px, py - 22), "legend", font=bold, fill=TEXT_RGB)
    sw = lay.swatch_px
    for k, (label, code) in enumerate(LEGEND):
        y0 = py + k * lay.row_px
        if code == INFLATED_SAMPLE:  # the inflation ramp, left (low cost) to right (high)
            ramp = COST_LUT[np.linspace(1, 252, sw).astype(np.intp)][None, :, :].repeat(sw, axis=0)
            canvas.paste(Image.fromarray(np.ascontiguousarray(ramp), mode="RGB"), (px, y0))
        else:
            draw.rectangle((px, y0, px + sw - 1, y0 + sw - 1), fill=tuple(int(v) for v in COST_LUT[code]))
        draw.rectangle((px - 1, y0 - 1, px + sw, y0 + sw), outline=(90, 90, 90))
        draw.text((px + sw + 8, y0), label, font=small, fill=TEXT_RGB)
    y0 = py + len(LEGEND) * lay.row_px
    cx, cy = px + sw / 2, y0 + sw / 2
    draw.polygon(
        [(cx + sw / 2, cy), (cx - sw / 2, cy - sw / 2), (cx - sw / 2, cy + sw / 2)],
        fill=ROBOT_RGB,
        outline=(255, 255, 255),
    )
    robot_label = "robot (heading)"
    if info.robot_pose is None:
        robot_label = "robot: no pose"
    elif not on_map:
        robot_label = "robot: off the map"
    draw.text((px + sw + 8, y0), robot_label, font=small, fill=TEXT_RGB)

    # scale bar, its length written under it
    bar_m = scale_bar_m(info.resolution_m, scale, PANEL_PX - 30)
    bar_px = max(1, round(bar_m * scale / info.resolution_m))
    y0 += lay.row_px + 18
    draw.text((px, y0 - 16), "scale", font=bold, fill=TEXT_RGB)
    draw.rectangle((px, y0 + 4, px + bar_px - 1, y0 + 9), fill=(0, 0, 0))
    for tick_x in (px, px + bar_px - 2):  # end ticks inside the bar, so it is exactly bar_px long
        draw.rectangle((tick_x, y0, tick_x + 1, y0 + 12), fill=(0, 0, 0))
    draw.text((px, y0 + 15), _length_label(bar_m), font=small, fill=TEXT_RGB)
    y0 += 40
    size_x, size_y = cols * info.resolution_m, rows * info.resolution_m
    draw.text((px, y0), f"map {size_x:g} x {size_y:g} m", font=small, fill=TEXT_RGB)
    draw.text((px, y0 + 16), "+x right, +y up", font=small, fill=TEXT_RGB)
    if info.robot_pose is not None:
        rx, ry, yaw = info.robot_pose
        draw.text(
            (px, y0 + 32),
            f"robot {rx:.2f}, {ry:.2f} m, {math.degrees(yaw):.0f} deg",
            font=small,
            fill=TEXT_RGB,
        )
    return _png(canvas)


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
