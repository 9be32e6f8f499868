"""Starlette application of the explorer: one static page and a JSON API.

Endpoints (every POST takes a JSON body, see :func:`uav_secrecy.explore.service.parse_request`; every GET
download takes the same body as a ``state`` query parameter):

=========================  ==================================================================
``GET /``                  the page (``static/index.html``; ``/static/*`` its script and style)
``GET /api/initial``       the starting scenario, controls and view
``POST /api/solve``        plan of the chosen scheme + the rates of the schemes offered (or infeasibility);
                           with a ``[jammer]`` also its path, its power and the rate without it
``POST /api/heatmap``      secrecy rate at the optimal altitude on the view
``POST /api/static``       the quasi-stationary optimum (``solve_static``)
``POST /api/bound``        the certificate (background process, newest request wins; with a jammer
                           ``status: "unavailable"``)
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
from ..validation import PicklableError
from . import service

MAX_BODY_BYTES = 1 << 20
_MAX_CLIENTS = 1000


class _BadRequest(PicklableError, Exception):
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


class _Explorer:
    """State and request handlers of one explorer application (see :func:`create_app`)."""

    def __init__(self, scenario: Scenario, bound_seconds: float, bound_process: bool) -> None:
        self.initial = service.initial_state(scenario)
        self.bound_seconds = bound_seconds
        self.bound_process = bound_process
        self.edits = _Edits()
        self.solve_pool = ThreadPoolExecutor(1, thread_name_prefix="explore-solve")
        self.heat_pool = ThreadPoolExecutor(1, thread_name_prefix="explore-heat")
        # downloads; matplotlib is not thread-safe
        self.misc_pool = ThreadPoolExecutor(1, thread_name_prefix="explore-misc")
        self.runner: Any = None
        self.bound_client: Any = None

    @staticmethod
    async def _in(pool: ThreadPoolExecutor, fn: Callable, *args):
        return await asyncio.get_running_loop().run_in_executor(pool, fn, *args)

    def _unless_stale(self, fn: Callable, req: service.Request) -> Callable[[], dict]:
        def job() -> dict:
            if self.edits.is_stale(req.client, req.edit):  # a newer edit arrived while this one queued
                return {"edit": req.edit, "status": "stale"}
            return fn(req)
        return job

    @staticmethod
    async def _parse(request: HttpRequest) -> service.Request:
        return service.parse_request(await _read_body(request))

    # -- pages -------------------------------------------------------------- #
    async def index(self, request: HttpRequest) -> Response:
        html = resources.files("uav_secrecy.explore").joinpath("static/index.html").read_text(encoding="utf-8")
        return Response(html, media_type="text/html; charset=utf-8", headers={"Cache-Control": "no-store"})

    async def api_initial(self, request: HttpRequest) -> Response:
        return JSONResponse(self.initial)

    # -- live API ----------------------------------------------------------- #
    async def api_solve(self, request: HttpRequest) -> Response:
        req = await self._parse(request)
        if not self.edits.see(req.client, req.edit):
            return JSONResponse({"edit": req.edit, "status": "stale"})
        if self.runner is not None:
            self.runner.touch()
            if self.bound_client == req.client:
                self.runner.cancel()  # the running certificate is for an older edit of this page
        return JSONResponse(await self._in(self.solve_pool, self._unless_stale(service.solve_payload, req)))

    def _on_heat_pool(self, payload: Callable) -> Callable:
        """Handler that computes ``payload(req)`` on the heat-map pool, unless the edit is stale."""
        async def handler(request: HttpRequest) -> Response:
            req = await self._parse(request)
            if not self.edits.see(req.client, req.edit):
                return JSONResponse({"edit": req.edit, "status": "stale"})
            return JSONResponse(await self._in(self.heat_pool, self._unless_stale(payload, req)))
        return handler

    async def api_bound(self, request: HttpRequest) -> Response:
        req = await self._parse(request)
        if not self.edits.see(req.client, req.edit):
            return JSONResponse({"edit": req.edit, "status": "stale"})
        if req.scenario.jammer is not None:  # nothing to compute: the bound covers one UAV
            return JSONResponse({"edit": req.edit, "status": "unavailable", "message": service.NO_JAMMING_CERTIFICATE})
        job = {"scenario_dict": req.scenario.to_dict(), "name": req.scenario.name, "scheme": req.scheme,
               "edit": req.edit, "seconds": self.bound_seconds}
        if self.runner is None:
            result = await self._in(self.misc_pool, lambda: service.bound_payload(**job))
        else:
            self.bound_client = req.client
            result = await asyncio.get_running_loop().run_in_executor(None, self.runner.run, job)
        if result is None or self.edits.is_stale(req.client, req.edit):
            return JSONResponse({"edit": req.edit, "status": "stale"})
        if result.get("status") == "error":
            return _error(400, result["error"])
        if result.get("status") == "internal":
            return _error(500, result["error"])
        return JSONResponse(result)

    # -- downloads ---------------------------------------------------------- #
    @staticmethod
    def _attachment(filename: str) -> dict[str, str]:
        return {"Content-Disposition": f'attachment; filename="{filename}"', "Cache-Control": "no-store"}

    async def dl_toml(self, request: HttpRequest) -> Response:
        req = await self._parse(request)
        return Response(req.scenario.to_toml(), media_type="application/toml; charset=utf-8",
                        headers=self._attachment(f"{req.scenario.name}.toml"))

    async def dl_plan(self, request: HttpRequest) -> Response:
        req = await self._parse(request)
        text = await self._in(self.misc_pool, service.plan_json, req)
        return Response(text, media_type="application/json",
                        headers=self._attachment(f"{req.scenario.name}-{req.scheme}-plan.json"))

    async def dl_figure(self, request: HttpRequest) -> Response:
        req = await self._parse(request)
        png = await self._in(self.misc_pool, service.figure_png, req)
        return Response(png, media_type="image/png",
                        headers=self._attachment(f"{req.scenario.name}-{req.scheme}-{req.which}.png"))

    # -- life cycle --------------------------------------------------------- #
    def _warm_up(self) -> None:
        """Load the compiled kernels (nominal, robust, with and without a jammer) before the first edit needs them."""
        scenario = self.initial["scenario"]
        other = {k: v for k, v in scenario.items() if k != "jammer"}
        if "jammer" not in scenario:
            other["jammer"] = service.default_jammer(Scenario.from_dict(scenario))
        for data, overrides in ((scenario, {}), (scenario, {"nodes.eavesdropper_uncertainty_m": 1.0}), (other, {})):
            try:
                service.solve_payload(service.parse_request(
                    {"scenario": data, "name": self.initial["name"], "overrides": overrides}))
            except ScenarioError:
                pass

    def stop_workers(self) -> None:
        """End the certificate's worker processes (a running certificate's request answers "stale" at once) and
        the queued work: the server calls this when it starts shutting down, so that nothing holds the exit."""
        if self.runner is not None:
            self.runner.close()
        for pool in (self.solve_pool, self.heat_pool, self.misc_pool):
            pool.shutdown(wait=False, cancel_futures=True)

    @asynccontextmanager
    async def lifespan(self, app: Starlette):
        if self.bound_process:
            from .bound_worker import BoundRunner

            self.runner = BoundRunner()
        self.solve_pool.submit(self._warm_up)  # numba caches load on the first solve
        try:
            yield
        finally:
            self.stop_workers()

    def routes(self) -> list:
        static_dir = resources.files("uav_secrecy.explore").joinpath("static")
        return [
            Route("/", _guard(self.index), methods=["GET"]),
            Route("/api/initial", _guard(self.api_initial), methods=["GET"]),
            Route("/favicon.ico", _no_icon, methods=["GET"]),
            Route("/api/solve", _guard(self.api_solve), methods=["POST"]),
            Route("/api/heatmap", _guard(self._on_heat_pool(service.heatmap_payload)), methods=["POST"]),
            Route("/api/static", _guard(self._on_heat_pool(service.static_payload)), methods=["POST"]),
            Route("/api/bound", _guard(self.api_bound), methods=["POST"]),
            Route("/api/scenario.toml", _guard(self.dl_toml), methods=["GET", "POST"]),
            Route("/api/plan.json", _guard(self.dl_plan), methods=["GET", "POST"]),
            Route("/api/figure.png", _guard(self.dl_figure), methods=["GET", "POST"]),
            Mount("/static", app=StaticFiles(directory=str(static_dir)), name="static"),
        ]


def create_app(scenario: Scenario, *, bound_seconds: float = service.BOUND_SECONDS,
               bound_process: bool = True) -> Starlette:
    """The explorer application for ``scenario`` (the page's starting point).

    ``bound_seconds``: deterministic budget of each certificate; ``bound_process=False`` computes it in a
    thread instead of the cancellable worker process (tests)."""
    explorer = _Explorer(scenario, bound_seconds, bound_process)
    app = Starlette(routes=explorer.routes(), lifespan=explorer.lifespan)
    app.state.stop_workers = explorer.stop_workers
    return app
