"""The monitor's HTTP API (FastAPI). Built around a ``FleetState`` (one ``MonitorState`` per robot); the
node feeds it.

``/health`` answers 503 while the pipeline is degraded so load balancers and scripts can poll it.
The OpenAPI document is at ``/openapi.json`` with interactive docs at ``/docs``.
"""

from __future__ import annotations

import asyncio
import json
import os
import time
from collections.abc import AsyncIterator, Callable
from typing import Any

from fastapi import FastAPI, Query, Request
from fastapi.responses import HTMLResponse, JSONResponse, PlainTextResponse, Response, StreamingResponse
from prometheus_client import generate_latest

from glareguard.services.monitor.dashboard import DASHBOARD_HTML
from glareguard.services.monitor.metrics import CONTENT_TYPE as METRICS_CONTENT_TYPE
from glareguard.services.monitor.metrics import fleet_registry
from glareguard.services.monitor.render import MapInfo, costmap_png, reliability_png
from glareguard.services.monitor.state import END_TO_END, FleetState, MonitorState

PNG: dict[str, Any] = {"content": {"image/png": {}}}
ROBOT_HELP = "robot id (one of /robots); the default (first) robot when left out"
NOT_WATCHED: dict[int | str, dict[str, Any]] = {404: {"description": "robot not watched by this monitor"}}


class _NotWatched(Exception):
    def __init__(self, robot: str, watched: list[str]) -> None:
        self.robot, self.watched = robot, watched


def _event(state: MonitorState) -> dict[str, Any]:
    now = time.monotonic()
    health = state.health(now)
    lat = state.latency.summary(now).get(END_TO_END, {})
    meta = state.costmap_meta()
    slow = state.slowdown(now)
    return {
        "t": time.time(),
        "robot_id": state.robot_id,
        "status": health["status"],
        "services": {
            n: {"healthy": e["healthy"], "state": e["state"]} for n, e in health["services"].items()
        },
        "fallback": health["fallback"],
        "reasons": health["reasons"],
        "problems": health["problems"],
        "method": health["method"],
        "gated": health["gated"],
        "gated_share": health["gated_share"],
        "costmaps_in_window": health["costmaps_in_window"],
        "ungated_in_window": health["ungated_in_window"],
        "reused_in_window": health["reused_in_window"],
        "own_map_in_window": health["own_map_in_window"],
        "max_reliability_offset_ms": health["max_reliability_offset_ms"],
        "gate_window_s": health["gate_window_s"],
        "costmap_age_s": health["costmap_age_s"],
        "cameras": health["cameras"],
        "costmap_seq": None if meta is None else meta["seq"],
        "e2e_p50_ms": lat.get("p50"),
        "e2e_p99_ms": lat.get("p99"),
        "slowdown_active": slow.get("active"),
        "slowdown_reason": slow.get("reason"),
        "ratio": slow.get("ratio"),
        "ungated_share": slow.get("ungated_share"),
        "effective_active": slow["effective_active"],
        "effective_reasons": slow["effective_reasons"],
    }


def create_app(fleet: FleetState | MonitorState, stopping: Callable[[], bool] | None = None) -> FastAPI:
    """The API over ``fleet`` (a single ``MonitorState`` is a one-robot fleet); open event streams end
    once ``stopping()`` is true (clean shutdown).

    Every per-robot endpoint takes ``?robot=<id>``; without it, it shows the default (first) robot.
    ``/health`` without ``robot`` is the fleet's: 200 only when every watched robot is healthy.
    """
    fleet = fleet if isinstance(fleet, FleetState) else FleetState.of(fleet)
    registry = fleet_registry(fleet)
    app = FastAPI(
        title="glareguard monitor",
        version="1",
        description="Health, latency, slow-down triggers and the live costmap of glareguard pipelines, "
        "one or several robots (`?robot=<id>`, see `/robots`).",
    )

    @app.exception_handler(_NotWatched)
    def not_watched(request: Request, exc: _NotWatched) -> JSONResponse:
        return JSONResponse(
            {"detail": f"robot {exc.robot!r} is not watched by this monitor", "robots": exc.watched},
            status_code=404,
        )

    def pick(robot: str | None) -> MonitorState:
        state = fleet.get(robot)
        if state is None:
            raise _NotWatched(str(robot), list(fleet.robots))
        return state

    @app.get("/robots", summary="Every watched robot with its health summary")
    def robots() -> dict[str, Any]:
        return {"default": fleet.default_id, "robots": fleet.summary()}

    @app.get(
        "/health",
        summary="Health of every watched robot, or of one with ?robot= (503 when not ok)",
        responses=NOT_WATCHED,
    )
    def health(robot: str | None = Query(None, description=ROBOT_HELP)) -> JSONResponse:
        body = fleet.health() if robot is None else pick(robot).health()
        # which process answers: `glareguard up` prints its monitor's URL only once its own pid does
        body["monitor_pid"] = os.getpid()
        return JSONResponse(body, status_code=200 if body["status"] == "ok" else 503)

    @app.get(
        "/latency",
        summary="Latency percentiles (ms) per stage and end to end over the sliding window",
        responses=NOT_WATCHED,
    )
    def latency(robot: str | None = Query(None, description=ROBOT_HELP)) -> dict[str, Any]:
        state = pick(robot)
        return {
            "robot_id": state.robot_id,
            "window_s": state.settings.latency_window_s,
            "end_to_end": "capture stamp at the source -> costmap received by the monitor",
            "stages": state.latency.summary(),
        }

    @app.get(
        "/slowdown",
        summary="Fusion's slow-down trigger (state, reason, ratio, thresholds, transitions) and the "
        "effective slow-down (trigger active or health degraded)",
        responses=NOT_WATCHED,
    )
    def slowdown(robot: str | None = Query(None, description=ROBOT_HELP)) -> dict[str, Any]:
        state = pick(robot)
        return {"robot_id": state.robot_id, **state.slowdown()}

    @app.get(
        "/costmap",
        summary="Metadata of the latest costmap",
        responses={404: {"description": "none yet, or robot not watched"}},
    )
    def costmap(robot: str | None = Query(None, description=ROBOT_HELP)) -> JSONResponse:
        state = pick(robot)
        meta = state.costmap_meta()
        if meta is None:
            return JSONResponse({"detail": "no costmap received yet"}, status_code=404)
        return JSONResponse({"robot_id": state.robot_id, **meta})

    @app.get(
        "/costmap.png",
        summary="The latest costmap as a PNG (+y up) with the robot, legend, scale bar, frame and an "
        "UNGATED marking when fused without the reliability gate",
        responses={200: PNG, 404: {}},
    )
    def costmap_image(
        scale: int = Query(2, ge=1, le=8),
        bare: bool = Query(False, description="the map alone: no header, robot, legend or scale bar"),
        robot: str | None = Query(None, description=ROBOT_HELP),
    ) -> Response:
        cm = pick(robot).costmap()
        if cm is None:
            return JSONResponse({"detail": "no costmap received yet"}, status_code=404)
        info = MapInfo(
            resolution_m=cm.resolution_m,
            origin_xy_m=cm.origin_xy_m,
            frame_id=cm.frame_id,
            robot_pose=cm.robot_pose,
            gated=cm.gated,
            method=cm.method,
        )
        png = costmap_png(cm.costs, scale, None if bare else info)
        return Response(png, media_type="image/png", headers={"Cache-Control": "no-store"})

    @app.get(
        "/reliability.png",
        summary="Latest reliability map (downsampled) over the camera image",
        responses={200: PNG, 404: {}},
    )
    def reliability_image(robot: str | None = Query(None, description=ROBOT_HELP)) -> Response:
        state = pick(robot)
        preview, meta = state.reliability_preview()
        if preview is None:
            return JSONResponse({"detail": "no reliability map received yet"}, status_code=404)
        png = reliability_png(preview, float(meta.get("tau_r", 0.3)), state.rgb_preview())
        return Response(png, media_type="image/png", headers={"Cache-Control": "no-store"})

    @app.get("/reliability", summary="Metadata of the latest reliability map", responses=NOT_WATCHED)
    def reliability(robot: str | None = Query(None, description=ROBOT_HELP)) -> dict[str, Any]:
        return pick(robot).reliability_preview()[1]

    @app.get(
        "/metrics",
        summary="Prometheus text exposition (prometheus_client), every sample labelled robot=<id> "
        "but glareguard_fleet_healthy",
        response_class=PlainTextResponse,
    )
    def metrics() -> PlainTextResponse:
        return PlainTextResponse(generate_latest(registry), media_type=METRICS_CONTENT_TYPE)

    @app.get("/events", summary="Server-sent events: a status snapshot every interval")
    async def events(
        request: Request,
        limit: int = Query(0, ge=0, description="stop after N events; 0 = never"),
        robot: str | None = Query(None, description=ROBOT_HELP),
    ) -> StreamingResponse:
        state = pick(robot)

        async def stream() -> AsyncIterator[str]:
            sent = 0
            while limit == 0 or sent < limit:
                if await request.is_disconnected() or (stopping is not None and stopping()):
                    break
                yield f"event: status\ndata: {json.dumps(_event(state))}\n\n"
                sent += 1
                if limit == 0 or sent < limit:
                    await asyncio.sleep(state.settings.sse_interval_s)  # the stream's cadence

        return StreamingResponse(
            stream(), media_type="text/event-stream", headers={"Cache-Control": "no-store"}
        )

    @app.get("/", response_class=HTMLResponse, summary="Live dashboard")
    def dashboard(robot: str | None = Query(None, description=ROBOT_HELP)) -> HTMLResponse:
        pick(robot)  # an unknown robot is a 404, not a page that never updates
        return HTMLResponse(DASHBOARD_HTML)

    return app
