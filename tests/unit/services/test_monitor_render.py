"""render.costmap_png: +y up, the robot marker where its pose says (pointing along its heading), the
legend and scale bar in the panel, and a visible UNGATED marking on a map fused without the gate."""

from __future__ import annotations

import io
import math

import numpy as np
import numpy.typing as npt
import pytest
from PIL import Image

from glareguard.services.monitor import render
from glareguard.services.monitor.app import create_app
from glareguard.services.monitor.render import (
    COST_LUT,
    HEADER_RGB,
    LEGEND,
    ROBOT_RGB,
    UNGATED_RGB,
    MapInfo,
    costmap_png,
    layout,
    scale_bar_m,
    world_to_px,
)
from glareguard.services.monitor.settings import MonitorSettings
from glareguard.services.monitor.state import MonitorState
from tests.unit.services.test_monitor import get
from tests.unit.services.test_monitor_health import make_costmap

ROWS, COLS, SCALE, RES = 60, 80, 3, 0.05


def pixels(png: bytes) -> npt.NDArray[np.uint8]:
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def free_map() -> npt.NDArray[np.uint8]:
    costs = np.zeros((ROWS, COLS), np.uint8)
    costs[0, :] = 254  # the lowest row (y = origin) is lethal: drawn at the bottom
    return costs


def info(pose: tuple[float, float, float] | None, gated: bool = True) -> MapInfo:
    return MapInfo(
        resolution_m=RES,
        origin_xy_m=(-1.0, -0.5),
        frame_id="odom",
        robot_pose=pose,
        gated=gated,
        method="drm_rgf" if gated else "validity_gating",
    )


def robot_pixels(img: npt.NDArray[np.uint8]) -> npt.NDArray[np.intp]:
    """(x, y) of the marker-coloured pixels inside the map area."""
    lay = layout(ROWS, COLS, SCALE)
    area = img[lay.map_y0 : lay.map_y0 + lay.map_h, lay.map_x0 : lay.map_x0 + lay.map_w]
    ys, xs = np.nonzero(np.all(area == ROBOT_RGB, axis=-1))
    return np.stack([xs + lay.map_x0, ys + lay.map_y0], axis=1)


def test_bare_map_keeps_plus_y_up() -> None:
    img = pixels(costmap_png(free_map(), 2))
    assert img.shape == (ROWS * 2, COLS * 2, 3)
    assert (img[-1, 0] == COST_LUT[254]).all() and (img[0, 0] == COST_LUT[0]).all()


@pytest.mark.parametrize("yaw", [0.0, math.pi / 2, 2.5, -math.pi / 4])
def test_robot_marker_is_at_the_pose_and_points_along_the_heading(yaw: float) -> None:
    pose = (0.6, 0.9, yaw)  # cell (col 32, row 28) of the map
    img = pixels(costmap_png(free_map(), SCALE, info(pose)))
    lay = layout(ROWS, COLS, SCALE)
    assert img.shape == (lay.height, lay.width, 3)
    px, py = world_to_px(pose[:2], ROWS, SCALE, info(pose), lay)
    assert (px, py) == pytest.approx((lay.map_x0 + 32 * SCALE, lay.map_y0 + (ROWS - 28) * SCALE))
    pts = robot_pixels(img)
    assert len(pts) > 60
    cx, cy = pts.mean(axis=0)
    assert math.hypot(cx - px, cy - py) < 2.5  # the triangle's centroid is the robot's position
    # its tip, the marker pixel farthest from the position, lies along the heading (image y is down)
    far = pts[np.argmax(np.hypot(pts[:, 0] - px, pts[:, 1] - py))]
    angle = math.atan2(-(far[1] - py), far[0] - px)
    assert abs((angle - yaw + math.pi) % (2 * math.pi) - math.pi) < math.radians(12)


def test_no_pose_or_a_pose_off_the_map_draws_no_marker_on_it() -> None:
    assert len(robot_pixels(pixels(costmap_png(free_map(), SCALE, info(None))))) == 0
    assert len(robot_pixels(pixels(costmap_png(free_map(), SCALE, info((50.0, 50.0, 0.0)))))) == 0


def test_legend_header_and_scale_bar() -> None:
    img = pixels(costmap_png(free_map(), SCALE, info((0.0, 0.0, 0.0))))
    lay = layout(ROWS, COLS, SCALE)
    assert lay.panel_x0 >= COLS * SCALE and lay.width == lay.panel_x0 + render.PANEL_PX
    x = lay.panel_x0 + 10 + lay.swatch_px // 2
    for k, (label, code) in enumerate(LEGEND):
        y = lay.legend_y0 + k * lay.row_px + lay.swatch_px // 2
        if code == render.INFLATED_SAMPLE:  # a ramp: its middle is some inflation colour
            assert tuple(img[y, x]) in {tuple(c) for c in COST_LUT[1:253]}, label
        else:
            assert tuple(img[y, x]) == tuple(COST_LUT[code]), label
    # the robot's legend row shows the marker colour
    y = lay.legend_y0 + len(LEGEND) * lay.row_px + lay.swatch_px // 2
    assert tuple(img[y, x]) == ROBOT_RGB
    assert tuple(img[2, 2]) == HEADER_RGB  # gated: dark header
    # the scale bar: 2 m at 3 px per 5 cm is 120 px of black in the panel
    assert scale_bar_m(RES, SCALE, render.PANEL_PX - 30) == 2.0
    panel = img[:, lay.panel_x0 :]
    black_runs = np.all(panel == (0, 0, 0), axis=-1).sum(axis=1)
    assert black_runs.max() == 120
    assert scale_bar_m(0.05, 1, 140) == 5.0 and scale_bar_m(0.01, 8, 100) == 0.1
    assert scale_bar_m(0.001, 8, 100) == 0.05  # nothing fits (5 cm = 400 px): the shortest


def test_ungated_map_is_marked() -> None:
    pose = (0.0, 0.0, 0.0)
    gated = pixels(costmap_png(free_map(), SCALE, info(pose, gated=True)))
    ungated = pixels(costmap_png(free_map(), SCALE, info(pose, gated=False)))
    lay = layout(ROWS, COLS, SCALE)
    red = np.all(ungated == UNGATED_RGB, axis=-1)
    assert tuple(ungated[2, 2]) == UNGATED_RGB  # red header
    assert (
        red[lay.map_y0, lay.map_x0] and red[lay.map_y0 + lay.map_h - 1, lay.map_x0 + lay.map_w - 1]
    )  # frame
    inner = red[lay.map_y0 + 8 : lay.map_y0 + lay.map_h - 8, lay.map_x0 + 8 : lay.map_x0 + lay.map_w - 8]
    assert inner.sum() > 100  # the UNGATED lettering on the map
    assert not np.all(gated == UNGATED_RGB, axis=-1).any()


def test_http_costmap_png_is_annotated_unless_bare() -> None:
    state = MonitorState(MonitorSettings(robot_id="r1"))
    app = create_app(state)
    state.on_costmap(make_costmap(1, gated=False, pose=(0.1, 0.1, 1.0)), received_ns=0)
    png = pixels(get(app, "/costmap.png?scale=2").content)
    lay = layout(4, 4, 2)
    assert png.shape == (lay.height, lay.width, 3) and tuple(png[2, 2]) == UNGATED_RGB
    bare = pixels(get(app, "/costmap.png?scale=2&bare=true").content)
    assert bare.shape == (8, 8, 3)
