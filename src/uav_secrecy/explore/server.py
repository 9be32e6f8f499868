"""Starlette application of the explorer: one static page and a JSON API.

Endpoints (every POST takes a JSON body, see :func:`uav_secrecy.explore.service.parse_request`; every GET
download takes the same body as a ``state`` query parameter):

=========================  ==================================================================
``GET /``                  the page (``static/index.html``; ``/static/*`` its script and style)
``GET /api/initial``       the starting scenario, controls and view
``POST /api/solve``        plan of the chosen scheme + the four schemes' rates (or infeasibility)
``POST /api/heatmap``      secrecy rate at the optimal altitude on the view
``POST /api/static``       the quasi-stationary optimum (``solve_static``)
``POST /api/bound``        the certificate (background process, newest request wins)
``GET|POST /api/scenario.toml``, ``/api/plan.json``, ``/api/figure.png``   downloads
=========================  ==================================================================

Bad input: HTTP 400 ``{"error": "<key>: <problem>; <fix>"}`` (the CLI's ScenarioError line). Anything
unexpected: HTTP 500 ``{"error": "internal error ..."}``, one line, no traceback. Each request carries
``client`` and ``edit``; work for an edit older than the client's newest is skipped (``status: "stale"``).
"""

from __future__ import annotations

import asyncio
import json
import os
import threading
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from contextlib import asynccontextmanager
from importlib import resources
from typing import Any, Callable

from starlette.applications import Starlette
from starlette.requests import Request as HttpRequest
from starlette.responses import JSONResponse, Response
from starlette.routing import Mount, Route
from starlette.staticfiles import StaticFiles

from ..scenario import Scenario, ScenarioError
from . import service

MAX_BODY_BYTES = 1 << 20
_MAX_CLIENTS = 1000


class _BadRequest(Exception):
    def __init__(self, message: str, status: int = 400):
        super().__init__(message)
        self.status = status


class _Edits:
    """Newest edit id seen per client (bounded LRU)."""

    def __init__(self) -> None:
        self._latest: OrderedDict[str, int] = OrderedDict()
        self._lock = threading.Lock()

    def see(self, client: str, edit: int) -> bool:
        """Record ``edit``; False if the client already sent a newer one (this request is stale)."""
        with self._lock:
            latest = self._latest.get(client, -1)
            if edit < latest:
                return False
            self._latest[client] = edit
            self._latest.move_to_end(client)
            while len(self._latest) > _MAX_CLIENTS:
                self._latest.popitem(last=False)
            return True

    def is_stale(self, client: str, edit: int) -> bool:
        with self._lock:
            return edit < self._latest.get(client, -1)


def _one_line(text: str, limit: int = 300) -> str:
    return " ".join(str(text).split())[:limit]


def _error(status: int, message: str) -> JSONResponse:
    return JSONResponse({"error": _one_line(message)}, status_code=status)


async def _read_body(request: HttpRequest) -> Any:
    if request.method == "GET":
        raw = request.query_params.get("state")
        if raw is None:
            raise _BadRequest("state: missing query parameter; pass the request JSON as ?state=...")
        data = raw.encode("utf-8", "surrogatepass")
    else:
        length = request.headers.get("content-length")
        if length is not None and (not length.isdigit() or int(length) > MAX_BODY_BYTES):
            raise _BadRequest(f"request body is larger than {MAX_BODY_BYTES} bytes; send a smaller scenario", 413)
        data = b""
        async for chunk in request.stream():
            data += chunk
            if len(data) > MAX_BODY_BYTES:
                raise _BadRequest(f"request body is larger than {MAX_BODY_BYTES} bytes; send a smaller scenario", 413)
    if len(data) > MAX_BODY_BYTES:
        raise _BadRequest(f"request is larger than {MAX_BODY_BYTES} bytes; send a smaller scenario", 413)
    try:
        return json.loads(data.decode("utf-8"), parse_constant=_reject_constant)
    except (UnicodeDecodeError, ValueError, RecursionError) as exc:
        raise _BadRequest(f"request body is not valid JSON ({_one_line(exc, 80)}); send a JSON object") from None


def _reject_constant(name: str):
    raise ValueError(f"{name} is not a number in JSON")


def _guard(handler: Callable):
    """Map ScenarioError -> 400, _BadRequest -> its status, anything else -> 500; always one JSON line."""

    async def wrapped(request: HttpRequest) -> Response:
        try:
            return await handler(request)
        except ScenarioError as exc:
            return _error(400, str(exc))
        except _BadRequest as exc:
            return _error(exc.status, str(exc))
        except asyncio.CancelledError:
            raise
        except Exception as exc:  # noqa: BLE001 - the server keeps serving
            if os.environ.get("UAV_SECRECY_DEBUG"):
                raise
            return _error(500, f"internal error {type(exc).__name__}: {exc} (please report it)")

    wrapped.__name__ = handler.__name__
    return wrapped


async def _no_icon(request: HttpRequest) -> Response:
    return Response(status_code=204)


def create_app(scenario: Scenario, *, bound_seconds: float = service.BOUND_SECONDS,
               bound_process: bool = True) -> Starlette:
    """The explorer application for ``scenario`` (the page's starting point).

    ``bound_seconds``: deterministic budget of each certificate; ``bound_process=False`` computes it in a
    thread instead of the cancellable worker process (tests)."""
    initial = service.initial_state(scenario)
    edits = _Edits()
    solve_pool = ThreadPoolExecutor(1, thread_name_prefix="explore-solve")
    heat_pool = ThreadPoolExecutor(1, thread_name_prefix="explore-heat")
    misc_pool = ThreadPoolExecutor(1, thread_name_prefix="explore-misc")  # downloads; matplotlib is not thread-safe
    state: dict[str, Any] = {"runner": None, "bound_client": None}

    async def _in(pool: ThreadPoolExecutor, fn: Callable, *args):
        return await asyncio.get_running_loop().run_in_executor(pool, fn, *args)

    def _unless_stale(fn: Callable, req: service.Request) -> Callable[[], dict]:
        def job() -> dict:
            if edits.is_stale(req.client, req.edit):  # a newer edit arrived while this one queued
                return {"edit": req.edit, "status": "stale"}
            return fn(req)
        return job

    async def _parse(request: HttpRequest) -> service.Request:
        return service.parse_request(await _read_body(request))

    # -- pages -------------------------------------------------------------- #
    async def index(request: HttpRequest) -> Response:
        html = resources.files("uav_secrecy.explore").joinpath("static/index.html").read_text(encoding="utf-8")
        return Response(html, media_type="text/html; charset=utf-8", headers={"Cache-Control": "no-store"})

    async def api_initial(request: HttpRequest) -> Response:
        return JSONResponse(initial)

    # -- live API ----------------------------------------------------------- #
    async def api_solve(request: HttpRequest) -> Response:
        req = await _parse(request)
        if not edits.see(req.client, req.edit):
            return JSONResponse({"edit": req.edit, "status": "stale"})
        runner = state["runner"]
        if runner is not None:
            runner.touch()
            if state["bound_client"] == req.client:
                runner.cancel()  # the running certificate is for an older edit of this page
        return JSONResponse(await _in(solve_pool, _unless_stale(service.solve_payload, req)))

    async def api_heatmap(request: HttpRequest) -> Response:
        req = await _parse(request)
        if not edits.see(req.client, req.edit):
            return JSONResponse({"edit": req.edit, "status": "stale"})
        return JSONResponse(await _in(heat_pool, _unless_stale(service.heatmap_payload, req)))

    async def api_static(request: HttpRequest) -> Response:
        req = await _parse(request)
        if not edits.see(req.client, req.edit):
            return JSONResponse({"edit": req.edit, "status": "stale"})
        return JSONResponse(await _in(heat_pool, _unless_stale(service.static_payload, req)))

    async def api_bound(request: HttpRequest) -> Response:
        req = await _parse(request)
        if not edits.see(req.client, req.edit):
            return JSONResponse({"edit": req.edit, "status": "stale"})
        job = {"scenario_dict": req.scenario.to_dict(), "name": req.scenario.name, "scheme": req.scheme,
               "edit": req.edit, "seconds": bound_seconds}
        runner = state["runner"]
        if runner is None:
            result = await _in(misc_pool, lambda: service.bound_payload(**job))
        else:
            state["bound_client"] = req.client
            result = await asyncio.get_running_loop().run_in_executor(None, runner.run, job)
        if result is None or edits.is_stale(req.client, req.edit):
            return JSONResponse({"edit": req.edit, "status": "stale"})
        if result.get("status") == "error":
            return _error(400, result["error"])
        if result.get("status") == "internal":
            return _error(500, result["error"])
        return JSONResponse(result)

    # -- downloads ---------------------------------------------------------- #
    def _attachment(filename: str) -> dict[str, str]:
        return {"Content-Disposition": f'attachment; filename="{filename}"', "Cache-Control": "no-store"}

    async def dl_toml(request: HttpRequest) -> Response:
        req = await _parse(request)
        return Response(req.scenario.to_toml(), media_type="application/toml; charset=utf-8",
                        headers=_attachment(f"{req.scenario.name}.toml"))

    async def dl_plan(request: HttpRequest) -> Response:
        req = await _parse(request)
        text = await _in(misc_pool, service.plan_json, req)
        return Response(text, media_type="application/json",
                        headers=_attachment(f"{req.scenario.name}-{req.scheme}-plan.json"))

    async def dl_figure(request: HttpRequest) -> Response:
        req = await _parse(request)
        png = await _in(misc_pool, service.figure_png, req)
        return Response(png, media_type="image/png",
                        headers=_attachment(f"{req.scenario.name}-{req.scheme}-{req.which}.png"))

    def _warm_up() -> None:
        """Load the compiled kernels (nominal and robust) before the first edit needs them."""
        for overrides in ({}, {"nodes.eavesdropper_uncertainty_m": 1.0}):
            try:
                service.solve_payload(service.parse_request(
                    {"scenario": initial["scenario"], "name": initial["name"], "overrides": overrides}))
            except ScenarioError:
                pass

    @asynccontextmanager
    async def lifespan(app: Starlette):
        if bound_process:
            from .bound_worker import BoundRunner

            state["runner"] = BoundRunner()
        solve_pool.submit(_warm_up)  # numba caches load on the first solve
        try:
            yield
        finally:
            if state["runner"] is not None:
                state["runner"].close()
            for pool in (solve_pool, heat_pool, misc_pool):
                pool.shutdown(wait=False, cancel_futures=True)

    static_dir = resources.files("uav_secrecy.explore").joinpath("static")
    routes = [
        Route("/", _guard(index), methods=["GET"]),
        Route("/api/initial", _guard(api_initial), methods=["GET"]),
        Route("/favicon.ico", _no_icon, methods=["GET"]),
        Route("/api/solve", _guard(api_solve), methods=["POST"]),
        Route("/api/heatmap", _guard(api_heatmap), methods=["POST"]),
        Route("/api/static", _guard(api_static), methods=["POST"]),
        Route("/api/bound", _guard(api_bound), methods=["POST"]),
        Route("/api/scenario.toml", _guard(dl_toml), methods=["GET", "POST"]),
        Route("/api/plan.json", _guard(dl_plan), methods=["GET", "POST"]),
        Route("/api/figure.png", _guard(dl_figure), methods=["GET", "POST"]),
        Mount("/static", app=StaticFiles(directory=str(static_dir)), name="static"),
    ]
    return Starlette(routes=routes, lifespan=lifespan)
