"""The view's web server: one static page, a JSON snapshot and a stream of frames.

aiohttp, on its own asyncio loop in a daemon thread. The run hands it each step by
:meth:`ViewServer.publish`, which swaps one reference and counts a version; the frame is
built here, once per version a page is sent: nothing the browsers do (a slow one, a
closed tab) can block or slow the run. Each page's stream
(server-sent events, ``GET /api/stream``) checks the version at most ``fps`` times a
second and sends the newest frame only, so a slow page skips frames; one that stops
reading for ``WRITE_TIMEOUT`` s is dropped (its unsent data is bounded by the socket's
buffer and one frame).

Endpoints: ``/`` the page; ``/api/scene`` the run's fixed part and the mode (``live``
or ``replay``); ``/api/state`` the step, the vehicles and the metrics; ``/api/stream``
the live frames; ``/api/frame?i=K`` a replay's K-th step; ``/api/history`` the chart's
points.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import json
import threading
import time
from importlib import resources
from typing import Any, Callable

from aiohttp import web

from .address import DEFAULT_HOST, ViewError, parse_address  # noqa: F401 (the server's errors)
from .frame import api_state, only_own

DEFAULT_FPS = 10.0  # frames a second to each page: what a browser redraws with ease
WRITE_TIMEOUT = 10.0  # s a page may take to take one frame before it is dropped
PING_S = 10.0  # a comment line on a quiet stream: a closed page is noticed


def _json(doc: Any) -> str:
    return json.dumps(doc, separators=(",", ":"))


class ViewServer:
    """Serves the page for a live run (:meth:`publish`) or a replay (:meth:`use_replay`)."""

    def __init__(self, host: str = DEFAULT_HOST, port: int = 0, fps: float = DEFAULT_FPS) -> None:
        self.host, self.port, self.fps = host, port, fps
        self.scene: dict[str, Any] | None = None
        self.replay: Any = None  # a .replay.Replay once in replay mode
        self._latest: Callable[[], dict[str, Any]] | None = None
        self._built: tuple[int, dict[str, Any]] | None = None
        self._version = 0
        self._history: list[list] = []
        self._running = False
        self._cache: dict[str | None, tuple[int, str]] = {}
        self._loop: asyncio.AbstractEventLoop | None = None
        self._thread: threading.Thread | None = None
        self._streams: set[asyncio.Task] = set()
        self.frames_sent = 0  # to every page, over the server's life (tests, benchmarks)

    # -- the run's side: never blocks --------------------------------------------------------
    def start_run(self, scene: dict[str, Any]) -> None:
        self.scene, self._latest, self._history, self._running = scene, None, [], True
        self._built = None
        self.replay = None

    def publish(self, frame: Callable[[], dict[str, Any]]) -> None:
        """The newest step, as a function that builds its frame (called in the server's
        thread, if a page asks): a reference swap."""
        self._latest = frame
        self._version += 1

    def _newest(self) -> tuple[int, dict[str, Any] | None]:
        """The newest frame and its version (built once per version)."""
        version, make = self._version, self._latest
        if make is None:
            return version, None
        if self._built is None or self._built[0] != version:
            self._built = (version, make())
        return self._built

    def add_history(self, row: list) -> None:
        self._history.append(row)

    def end_run(self) -> None:
        self._running = False

    def use_replay(self, replay: Any) -> None:
        """Serve ``replay`` (:class:`.replay.Replay`) from now on; live pages switch to it."""
        self.scene, self.replay = replay.scene, replay

    @property
    def mode(self) -> str:
        return "replay" if self.replay is not None else "live"

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}/"

    # -- life ------------------------------------------------------------------------------
    def start(self) -> ViewServer:
        """Bind and serve; ViewError (one line) if the address cannot be served."""
        ready: concurrent.futures.Future = concurrent.futures.Future()
        self._thread = threading.Thread(target=self._serve, args=(ready,), daemon=True,
                                        name="coopsearch-view")
        self._thread.start()
        try:
            ready.result(timeout=30)
        except OSError as e:
            self._thread.join(5)
            raise ViewError(f"{self.host}:{self.port}: cannot serve the view there "
                            f"({e.strerror or e})") from None
        return self

    def stop(self) -> None:
        loop, thread = self._loop, self._thread
        if loop is not None and thread is not None and thread.is_alive():
            loop.call_soon_threadsafe(self._shutdown)
            thread.join(10)

    def __enter__(self) -> ViewServer:
        return self.start() if self._thread is None else self

    def __exit__(self, *exc: Any) -> None:
        self.stop()

    def _serve(self, ready: concurrent.futures.Future) -> None:
        loop = asyncio.new_event_loop()
        self._loop = loop
        try:
            runner = loop.run_until_complete(self._open())
        except BaseException as e:  # handed to start(), in the caller's thread
            ready.set_exception(e)
            loop.close()
            return
        ready.set_result(None)
        try:
            loop.run_forever()
            loop.run_until_complete(runner.cleanup())
        finally:
            loop.close()

    def _shutdown(self) -> None:
        for task in list(self._streams):
            task.cancel()
        assert self._loop is not None
        self._loop.stop()

    async def _open(self) -> web.AppRunner:
        app = web.Application()
        app.router.add_get("/", self._page)
        app.router.add_get("/favicon.ico", self._none)
        app.router.add_get("/api/scene", self._scene)
        app.router.add_get("/api/state", self._state)
        app.router.add_get("/api/frame", self._frame)
        app.router.add_get("/api/history", self._hist)
        app.router.add_get("/api/stream", self._stream)
        runner = web.AppRunner(app, access_log=None, shutdown_timeout=0.5)
        await runner.setup()
        site = web.TCPSite(runner, self.host, self.port)
        try:
            await site.start()
        except BaseException:
            await runner.cleanup()
            raise
        self.port = runner.addresses[0][1]
        return runner

    # -- handlers --------------------------------------------------------------------------
    async def _page(self, request: web.Request) -> web.Response:
        text = (resources.files("sim_bridge.view") / "static" / "view.html").read_text("utf-8")
        return web.Response(text=text, content_type="text/html",
                            headers={"Cache-Control": "no-cache"})

    async def _none(self, request: web.Request) -> web.Response:
        return web.Response(status=204)

    async def _scene(self, request: web.Request) -> web.Response:
        if self.scene is None:
            return web.json_response({"error": "no run yet"}, status=503)
        doc = {**self.scene, "mode": self.mode, "running": self._running}
        if self.replay is not None:
            doc.update(self.replay.info())
        return web.json_response(doc)

    def _current(self) -> dict[str, Any] | None:
        if self.replay is not None:
            return self.replay.frame(len(self.replay) - 1)
        return self._newest()[1]

    async def _state(self, request: web.Request) -> web.Response:
        fr = self._current()
        if fr is None:
            return web.json_response({"error": "no step yet", "mode": self.mode}, status=503)
        return web.json_response(api_state(fr, self.mode))

    async def _frame(self, request: web.Request) -> web.Response:
        own = request.query.get("own")
        if self.replay is None:
            fr = self._newest()[1]
        else:
            try:
                i = int(request.query.get("i", len(self.replay) - 1))
            except ValueError:
                return web.json_response({"error": "i: an integer"}, status=400)
            fr = self.replay.frame(min(max(i, 0), len(self.replay) - 1))
        if fr is None:
            return web.json_response({"error": "no step yet"}, status=503)
        return web.Response(text=_json(only_own(fr, own)), content_type="application/json")

    async def _hist(self, request: web.Request) -> web.Response:
        rows = self.replay.history() if self.replay is not None else list(self._history)
        return web.Response(text=_json(rows), content_type="application/json")

    def _frame_text(self, version: int, fr: dict[str, Any], own: str | None) -> str:
        hit = self._cache.get(own)
        if hit is None or hit[0] != version:
            hit = (version, _json(only_own(fr, own)))
            self._cache[own] = hit
        return hit[1]

    async def _stream(self, request: web.Request) -> web.StreamResponse:
        task = asyncio.current_task()
        assert task is not None
        self._streams.add(task)
        resp = web.StreamResponse(headers={"Content-Type": "text/event-stream",
                                           "Cache-Control": "no-cache"})
        try:
            await resp.prepare(request)
            await self._feed(resp, request.query.get("own"))
        except (ConnectionError, asyncio.TimeoutError, asyncio.CancelledError):
            pass
        finally:
            self._streams.discard(task)
        return resp

    async def _feed(self, resp: web.StreamResponse, own: str | None) -> None:
        """Send the newest frame whenever there is a new one, at most ``fps`` a second."""
        seen, sent_rows, quiet = -1, 0, time.monotonic()
        while True:
            if self.replay is not None:
                await self._send(resp, "event: mode\ndata: replay\n\n")
                return
            version, fr = self._newest()
            if version != seen and fr is not None:
                rows = self._history[sent_rows:]
                sent_rows += len(rows)
                text = self._frame_text(version, fr, own)
                await self._send(resp, f'data: {{"frame":{text},"history":{_json(rows)}}}\n\n')
                self.frames_sent += 1
                seen, quiet = version, time.monotonic()
            elif time.monotonic() - quiet > PING_S:
                await self._send(resp, ": ping\n\n")
                quiet = time.monotonic()
            await asyncio.sleep(1.0 / self.fps)

    async def _send(self, resp: web.StreamResponse, text: str) -> None:
        await asyncio.wait_for(resp.write(text.encode("utf-8")), WRITE_TIMEOUT)
