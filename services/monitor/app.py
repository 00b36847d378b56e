"""The monitor's HTTP API (FastAPI). Built around a ``MonitorState``; the node feeds that state.

``/health`` answers 503 while the pipeline is degraded so load balancers and scripts can poll it.
The OpenAPI document is at ``/openapi.json`` with interactive docs at ``/docs``.
"""

from __future__ import annotations

import asyncio
import json
import time
from collections.abc import AsyncIterator, Callable
from typing import Any

from fastapi import FastAPI, Query, Request
from fastapi.responses import HTMLResponse, JSONResponse, PlainTextResponse, Response, StreamingResponse

from services.monitor.dashboard import DASHBOARD_HTML
from services.monitor.render import costmap_png, reliability_png
from services.monitor.state import END_TO_END, MonitorState

PNG: dict[str, Any] = {"content": {"image/png": {}}}


def _event(state: MonitorState) -> dict[str, Any]:
    health = state.health()
    lat = state.latency.summary().get(END_TO_END, {})
    meta = state.costmap_meta()
    slow = state.slowdown()
    return {
        "t": time.time(),
        "status": health["status"],
        "services": {
            n: {"healthy": e["healthy"], "state": e["state"]} for n, e in health["services"].items()
        },
        "fallback": health["fallback"],
        "costmap_seq": None if meta is None else meta["seq"],
        "e2e_p50_ms": lat.get("p50"),
        "e2e_p99_ms": lat.get("p99"),
        "slowdown_active": slow.get("active"),
        "ratio": slow.get("ratio"),
    }


def create_app(state: MonitorState, stopping: Callable[[], bool] | None = None) -> FastAPI:
    """The API over ``state``; open event streams end once ``stopping()`` is true (clean shutdown)."""
    app = FastAPI(
        title="glareguard monitor",
        version="1",
        description="Health, latency, slow-down triggers and the live costmap of a glareguard pipeline.",
    )

    @app.get("/health", summary="Pipeline health (503 when degraded)")
    def health() -> JSONResponse:
        body = state.health()
        return JSONResponse(body, status_code=200 if body["status"] == "ok" else 503)

    @app.get("/latency", summary="Latency percentiles (ms) per stage and end to end over the sliding window")
    def latency() -> dict[str, Any]:
        return {
            "window_s": state.settings.latency_window_s,
            "end_to_end": "capture stamp at the source -> costmap received by the monitor",
            "stages": state.latency.summary(),
        }

    @app.get("/slowdown", summary="Slow-down trigger state, ratio, thresholds and recent transitions")
    def slowdown() -> dict[str, Any]:
        return state.slowdown()

    @app.get(
        "/costmap", summary="Metadata of the latest costmap", responses={404: {"description": "none yet"}}
    )
    def costmap() -> JSONResponse:
        meta = state.costmap_meta()
        if meta is None:
            return JSONResponse({"detail": "no costmap received yet"}, status_code=404)
        return JSONResponse(meta)

    @app.get("/costmap.png", summary="The latest costmap as a PNG (+y up)", responses={200: PNG, 404: {}})
    def costmap_image(scale: int = Query(2, ge=1, le=8)) -> Response:
        cm = state.costmap()
        if cm is None:
            return JSONResponse({"detail": "no costmap received yet"}, status_code=404)
        return Response(
            costmap_png(cm.costs, scale), media_type="image/png", headers={"Cache-Control": "no-store"}
        )

    @app.get(
        "/reliability.png",
        summary="Latest reliability map (downsampled) over the camera image",
        responses={200: PNG, 404: {}},
    )
    def reliability_image() -> Response:
        preview, meta = state.reliability_preview()
        if preview is None:
            return JSONResponse({"detail": "no reliability map received yet"}, status_code=404)
        png = reliability_png(preview, float(meta.get("tau_r", 0.3)), state.rgb_preview())
        return Response(png, media_type="image/png", headers={"Cache-Control": "no-store"})

    @app.get("/reliability", summary="Metadata of the latest reliability map")
    def reliability() -> dict[str, Any]:
        return state.reliability_preview()[1]

    @app.get("/metrics", summary="Prometheus text exposition", response_class=PlainTextResponse)
    def metrics() -> PlainTextResponse:
        return PlainTextResponse(state.prometheus(), media_type="text/plain; version=0.0.4")

    @app.get("/events", summary="Server-sent events: a status snapshot every interval")
    async def events(
        request: Request, limit: int = Query(0, ge=0, description="stop after N events; 0 = never")
    ) -> StreamingResponse:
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
    def dashboard() -> HTMLResponse:
        return HTMLResponse(DASHBOARD_HTML)

    return app
