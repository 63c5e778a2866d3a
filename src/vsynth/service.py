"""The HTTP service of a model package: ``vsynth serve --model <package>`` (FastAPI on uvicorn).

  POST /v1/animate   application/json {"text": "...", "format": "json"|"mp4", "fps": 30, ...}
                     or a recording: Content-Type audio/wav, the WAV as the body, ?transcript=...&format=...
                     -> JSON (words, phones, DVs, landmarks, mouth curves and viseme track at fps) or an mp4
  GET  /healthz      the package, system and queue
  GET  /openapi.json the API's description (OpenAPI 3)
  WS   /v1/live      streaming synthesis: text or phone timings in, AAM frames out (vsynth.live)
  GET  /live         the live page: the speaker drawn in the browser from the AAM and the stream
  GET  /v1/face      the face model the page draws with (once); /v1/face/background.png

Every request is checked before any work: the text's length, the body's size (413, counted as it
arrives), the content type (415), the recording's header (a WAV of at most ``max_audio_s``, 422),
unknown JSON fields (422), the API key where one is set (401, header ``X-API-Key``). Nothing a
request holds becomes a file-system path (a recording goes to a temporary file the service names).
Synthesis runs on ``workers`` threads with at most ``queue`` requests waiting: beyond that the
answer is 503 with Retry-After, not a pile-up. One JSON line a request goes to the log (time, id,
route, kind, status, bytes, milliseconds). The web stack is ASGI (FastAPI, uvicorn) so that the
streaming synthesis to come can use WebSockets on the same server.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import os
import secrets
import shutil
import signal
import struct
import tempfile
import threading
import time
import uuid
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Literal

from fastapi import FastAPI, Request, WebSocket
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse, Response
from pydantic import BaseModel, ConfigDict, Field

log = logging.getLogger("vsynth.service")


@dataclass
class Limits:
    max_text: int = 1000  # characters of text
    max_body: int = 20 * 1024 * 1024  # bytes of any request body (a 60 s 44.1 kHz stereo WAV is 10.6 MB)
    max_audio_s: float = 60.0  # seconds of recording
    min_fps: float = 1.0
    max_fps: float = 120.0


class AnimateText(BaseModel):
    """Typed text to animate."""

    model_config = ConfigDict(extra="forbid")
    text: str = Field(min_length=1, description="the sentence(s), at most the service's max_text characters")
    format: Literal["json", "mp4"] = Field("json", description="json: timings, landmarks, visemes, curves; mp4: video")
    fps: float | None = Field(None, description="frame rate of the curves (default 30) or video (default: the "
                              "speaker's)")
    landmarks: bool = Field(True, description="include the 34 landmarks per frame (json)")
    curves: bool = Field(True, description="include the mouth curves and the viseme track (json)")
    speak: Literal["espeak"] | None = Field(None, description="espeak: spoken by eSpeak NG, the mouth timed to its "
                                            "audio (muxed into the mp4)")
    voice: str = Field("en-us", pattern=r"^[A-Za-z0-9_+-]{1,40}$", description="eSpeak NG's voice (with speak)")
    speak_rate: int = Field(175, ge=80, le=450, description="eSpeak NG's rate, words a minute (with speak)")
    pitch: int = Field(50, ge=0, le=99, description="eSpeak NG's pitch (with speak)")


class Overload(Exception):
    pass


class Gate:
    """At most ``workers`` running and ``queue`` waiting; one more is refused (503)."""

    def __init__(self, workers: int, queue: int):
        self.capacity = workers + queue
        self.running = 0
        self.lock = threading.Lock()
        self.pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="vsynth")

    async def run(self, fn, *args):
        with self.lock:
            if self.running >= self.capacity:
                raise Overload
            self.running += 1
        try:
            return await asyncio.wrap_future(self.pool.submit(fn, *args))
        finally:
            with self.lock:
                self.running -= 1


class BodyLimit:
    """ASGI middleware: a body over ``max_body`` bytes (declared, or counted as it arrives) is
    answered 413 after the rest is read and dropped (so that the client sees the answer)."""

    def __init__(self, app, max_body: int):
        self.app, self.max_body = app, max_body

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        t0 = time.perf_counter()
        declared = dict(scope["headers"]).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.max_body:
            return await self._refuse(scope, receive, send, t0)
        seen, started = 0, False

        async def counted():
            nonlocal seen
            msg = await receive()
            if msg["type"] == "http.request":
                seen += len(msg.get("body", b""))
                if seen > self.max_body:
                    raise _TooLarge
            return msg

        async def watched(msg):
            nonlocal started
            started = started or msg["type"] == "http.response.start"
            await send(msg)

        try:
            await self.app(scope, counted, watched)
        except _TooLarge:
            if not started:
                await self._refuse(scope, receive, send, t0)

    async def _refuse(self, scope, receive, send, t0) -> None:
        await self._drain(receive)
        response = _too_large(self.max_body)
        await response(scope, receive, send)
        log_request(uuid.uuid4().hex[:12], scope["method"], scope["path"], "-", 413, len(response.body), t0)

    @staticmethod
    async def _drain(receive) -> None:
        while True:
            msg = await receive()
            if msg["type"] != "http.request" or not msg.get("more_body"):
                return


def log_request(rid: str, method: str, path: str, kind: str, status: int, size: int, t0: float) -> None:
    """One JSON line a request: time, id, method, route, kind (text, audio), status, bytes, ms."""
    log.info(json.dumps({"time": round(time.time(), 3), "id": rid, "method": method, "path": path, "kind": kind,
                         "status": status, "bytes": size, "ms": round(1000 * (time.perf_counter() - t0), 1)}))


class _TooLarge(Exception):
    pass


def _too_large(limit: int) -> JSONResponse:
    return JSONResponse({"error": f"request body over {limit} bytes"}, status_code=413)


def _error(status: int, message: str, **headers) -> JSONResponse:
    return JSONResponse({"error": message}, status_code=status, headers=headers or None)


def wav_seconds(head: bytes) -> float:
    """The duration a WAV's header declares (RIFF/WAVE, its fmt and data chunks); ValueError for
    anything else."""
    if len(head) < 12 or head[:4] != b"RIFF" or head[8:12] != b"WAVE":
        raise ValueError("not a WAV recording (no RIFF/WAVE header)")
    pos, rate, block = 12, None, None
    while pos + 8 <= len(head):
        cid, size = head[pos : pos + 4], struct.unpack("<I", head[pos + 4 : pos + 8])[0]
        if cid == b"fmt ":
            if size < 16 or pos + 24 > len(head):
                raise ValueError("a WAV with a short fmt chunk")
            _fmt, channels, rate, _bps, block = struct.unpack("<HHIIH", head[pos + 8 : pos + 22])
            if not channels or not rate or not block:
                raise ValueError("a WAV whose fmt chunk gives no channels, rate or sample size")
        elif cid == b"data":
            if rate is None:
                raise ValueError("a WAV whose data comes before its fmt chunk")
            return size / (rate * block)
        pos += 8 + size + (size & 1)
    raise ValueError("a WAV with no data chunk")


def create_app(synth, api_key: str | None = None, workers: int = 1, queue: int = 8,
               limits: Limits | None = None, live=None, live_limits=None) -> FastAPI:
    """The ASGI app serving ``synth`` (a loaded :class:`vsynth.api.Synthesizer`); ``live``: the
    synthesizer of a streaming system for ``/v1/live`` and the live page (none: they answer that
    the package has no streaming system)."""
    from fastapi.responses import HTMLResponse

    from vsynth.api import InputError
    from vsynth.live import LiveLimits, face_model, serve_live, web_file

    limits = limits or Limits()
    live_limits = live_limits or LiveLimits()
    live_pool = ThreadPoolExecutor(max_workers=max(2, workers), thread_name_prefix="vsynth-live")
    live_count = {"open": 0}
    gate = Gate(workers, queue)
    tmp_root = tempfile.mkdtemp(prefix="vsynth-serve-")
    m = synth.package.manifest
    @contextlib.asynccontextmanager
    async def lifespan(app):
        yield
        gate.pool.shutdown(wait=False, cancel_futures=True)
        live_pool.shutdown(wait=False, cancel_futures=True)
        shutil.rmtree(tmp_root, ignore_errors=True)

    app = FastAPI(title="vsynth", version=m["vsynth_version"], docs_url=None, redoc_url=None, lifespan=lifespan,
                  description=f"Visual speech synthesis of speaker {m['speaker']} ({m['corpus'].get('name')}); "
                  f"data licence: {m['licence']}.")
    app.state.gate = gate

    @app.middleware("http")
    async def frame(request: Request, call_next):
        rid = uuid.uuid4().hex[:12]
        t0 = time.perf_counter()
        request.state.kind = "-"
        if api_key is not None and request.url.path not in ("/healthz", "/live", "/live.js"):
            # the header, or ?key= (what a page's <img> and WebSocket can send)
            given = request.headers.get("x-api-key") or request.query_params.get("key", "")
            if not secrets.compare_digest(given.encode(), api_key.encode()):
                response = _error(401, "missing or wrong API key (header X-API-Key, or ?key=)")
                _log(rid, request, response, t0)
                return response
        response = await call_next(request)
        _log(rid, request, response, t0)
        response.headers["X-Request-Id"] = rid
        return response

    def _log(rid, request, response, t0):
        log_request(rid, request.method, request.url.path, getattr(request.state, "kind", "-"), response.status_code,
                    int(response.headers.get("content-length", 0)), t0)

    @app.exception_handler(RequestValidationError)
    async def invalid(request: Request, exc: RequestValidationError):
        problems = [f"{'.'.join(str(x) for x in e['loc'] if x != 'body') or 'body'}: {e['msg']}" for e in exc.errors()]
        return _error(422, "; ".join(problems))

    @app.get("/healthz")
    def healthz() -> dict:
        """The service is up: its package, system and queue."""
        return {"status": "ok", "speaker": m["speaker"], "system": synth.system, "systems": list(m["systems"]),
                "running_or_waiting": gate.running, "capacity": gate.capacity,
                "live_system": live.system if live is not None else None, "live_streams": live_count["open"]}

    def no_live() -> JSONResponse:
        return _error(404, "this package has no streaming system (a feature system with lookahead_ms, e.g. "
                      "D_stream): the live page and /v1/live need one")

    face_cache: dict = {}

    @app.get("/v1/face")
    async def face():
        """The face model the live page draws the stream with: the AAM, the mesh, the background's
        pose and colour correction (arrays as little-endian base64)."""
        if live is None:
            return no_live()
        if "json" not in face_cache:
            face_cache["json"] = json.dumps(face_model(live)).encode()
        return Response(face_cache["json"], media_type="application/json")

    @app.get("/v1/face/background.png")
    async def background_png():
        """The speaker background (PNG) the page paints the mouth into."""
        return Response(live.package.file("aam/background.png").read_bytes() if live is not None else b"",
                        media_type="image/png", status_code=200 if live is not None else 404)

    @app.get("/live", response_class=HTMLResponse)
    async def live_page():
        """The live page: a text box, a play button; the speaker drawn from the stream."""
        return HTMLResponse(web_file("live.html").decode("utf-8"))

    @app.get("/live.js")
    async def live_js():
        return Response(web_file("live.js"), media_type="text/javascript")

    async def run_sync(fn):
        return await asyncio.get_running_loop().run_in_executor(live_pool, fn)

    @app.websocket("/v1/live")
    async def live_socket(ws: WebSocket):
        if live is None:
            await ws.accept()
            await ws.send_text(json.dumps({"type": "error", "error": json.loads(no_live().body)["error"]}))
            await ws.close(1008, "no streaming system")
            return
        await serve_live(ws, live, live_limits, run_sync, log.info, live_count, api_key)

    def respond(anim, fmt: str, fps: float | None, landmarks: bool = True, curves: bool = True) -> Response:
        if fmt == "json":
            body = json.dumps(anim.to_dict(fps=fps or 30.0, landmarks=landmarks, curves=curves)).encode()
            return Response(body, media_type="application/json")
        path = os.path.join(tmp_root, f"{uuid.uuid4().hex}.mp4")
        try:
            anim.render(path, fps=fps)
            with open(path, "rb") as f:
                return Response(f.read(), media_type="video/mp4")
        finally:
            if os.path.exists(path):
                os.unlink(path)

    def check_fps(fps):
        if fps is not None and not limits.min_fps <= fps <= limits.max_fps:
            raise InputError(f"fps: {fps:g} is outside {limits.min_fps:g}-{limits.max_fps:g}")

    async def run(request: Request, fn, *args):
        try:
            return await gate.run(fn, *args)
        except Overload:
            return _error(503, "the service is busy; try again", **{"Retry-After": "1"})
        except InputError as e:
            return _error(422, str(e))

    @app.post(
        "/v1/animate",
        responses={200: {"content": {"application/json": {}, "video/mp4": {}}}, 401: {}, 413: {}, 415: {}, 422: {},
                   503: {}},
        openapi_extra={"requestBody": {"content": {
            "application/json": {"schema": AnimateText.model_json_schema()},
            "audio/wav": {"schema": {"type": "string", "format": "binary"}}}, "required": True}},
    )
    async def animate(request: Request, transcript: str | None = None, format: Literal["json", "mp4"] = "json",
                      fps: float | None = None):
        """Animate typed text (a JSON body) or a recording (an audio/wav body; the query's transcript,
        else its words recognised). Answers JSON or an mp4, as ``format`` asks."""
        ctype = request.headers.get("content-type", "").split(";")[0].strip().lower()
        if ctype == "application/json":
            request.state.kind = "text"
            if transcript is not None:
                return _error(422, "transcript: goes with a recording (audio/wav), not with text")
            try:
                req = AnimateText.model_validate_json(await request.body())
            except ValueError as e:
                errors = getattr(e, "errors", lambda: [])()
                msg = "; ".join(f"{'.'.join(str(x) for x in err['loc']) or 'body'}: {err['msg']}" for err in errors)
                return _error(422, msg or f"not a JSON request: {e}")
            if len(req.text) > limits.max_text:
                return _error(422, f"text: {len(req.text)} characters; at most {limits.max_text}")

            def work():
                check_fps(req.fps)
                if req.speak:
                    from vsynth.speak import Voice

                    anim = synth.speak(req.text, "say", Voice(req.voice, req.speak_rate, req.pitch))
                else:
                    anim = synth.from_text(req.text, "say")
                return respond(anim, req.format, req.fps, req.landmarks, req.curves)

            return await run(request, work)
        if ctype in ("audio/wav", "audio/x-wav", "audio/wave", "audio/vnd.wave"):
            request.state.kind = "audio"
            body = await request.body()
            try:
                seconds = wav_seconds(body[:4096])
            except (ValueError, struct.error) as e:
                return _error(422, f"body: {e}")
            if seconds > limits.max_audio_s:
                return _error(422, f"body: a recording of {seconds:.0f} s; at most {limits.max_audio_s:g} s")
            if transcript is not None and len(transcript) > limits.max_text:
                return _error(422, f"transcript: {len(transcript)} characters; at most {limits.max_text}")

            def work():
                check_fps(fps)
                path = os.path.join(tmp_root, f"{uuid.uuid4().hex}.wav")
                with open(path, "wb") as f:
                    f.write(body)
                try:
                    anim = synth.from_audio(path, transcript, "audio")
                    return respond(anim, format, fps)
                finally:
                    os.unlink(path)

            return await run(request, work)
        return _error(415, f"Content-Type {ctype or 'none'}: send application/json (text) or audio/wav (a recording)")

    limited = BodyLimit(app, limits.max_body)
    limited.fastapi = app
    return limited


def serve(synth, host: str, port: int, api_key: str | None = None, workers: int = 1, queue: int = 8,
          log_file: str | None = None, live=None, live_limits=None, request_timeout: float = 30.0) -> int:
    """Serve until SIGINT/SIGTERM. ``port`` 0 takes a free one; the line 'listening on <url>' names it.
    ``request_timeout``: seconds a connection has to deliver a whole request (headers and body) from
    its first byte, or from connecting (the slow-client defence uvicorn lacks: :func:`_http_protocol`)."""
    import socket

    import uvicorn

    from vsynth.live import LiveLimits

    handler = logging.FileHandler(log_file) if log_file else logging.StreamHandler()
    handler.setFormatter(logging.Formatter("%(message)s"))
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="vsynth-warm-") as d:  # every model loaded before the first request
        synth.from_text("Hello.", "warm-up").render(os.path.join(d, "warm.mp4"))
    if live is not None:
        for frames in live.stream_text("Hello.", "warm-up"):
            if len(frames):
                live._to_points(frames)
    warm = time.perf_counter() - t0
    app = create_app(synth, api_key, workers, queue, live=live, live_limits=live_limits)
    sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, port))
    sock.listen(128)  # connections wait in the backlog from here on, before uvicorn accepts them
    url = f"http://{host}:{sock.getsockname()[1]}"
    live_note = f", live {live.system} ({url}/live)" if live is not None else ", no live system"
    print(f"vsynth serve: {synth.package.path}, system {synth.system}{live_note}; warm in {warm:.1f} s; "
          f"listening on {url}", flush=True)
    config = uvicorn.Config(app, log_config=None, access_log=False, timeout_graceful_shutdown=5,
                            http=_http_protocol(request_timeout),
                            ws=_ws_protocol((live_limits or LiveLimits()).socket_buffer))

    def stopped(sig, frame):  # uvicorn shuts down gracefully on SIGINT/SIGTERM, then raises it again here
        raise _Stopped

    signal.signal(signal.SIGTERM, stopped)
    try:
        uvicorn.Server(config).run(sockets=[sock])
    except (_Stopped, KeyboardInterrupt):
        pass
    print("vsynth serve: stopped", flush=True)
    return 0


class _Stopped(Exception):
    pass


def _http_protocol(timeout: float):
    """uvicorn's HTTP/1.1 protocol (h11) with a deadline on receiving each request: a connection
    must deliver a whole request, headers and body, within ``timeout`` seconds of its first byte
    (the first request: of connecting), else it is closed. uvicorn's own keep-alive timeout runs only
    between requests and restarts on every byte, so one byte every few seconds held a connection
    for ever (a slow-loris client; uvicorn issue 157); ``tests/bench/slow_clients.py`` measures it. A
    response being written, and a WebSocket once upgraded, are not timed."""
    import h11
    from uvicorn.protocols.http.h11_impl import H11Protocol

    class DeadlineH11Protocol(H11Protocol):
        def connection_made(self, transport):
            super().connection_made(transport)
            self._receipt = self.loop.call_later(timeout, self._receipt_expired)

        def data_received(self, data: bytes) -> None:
            if self._receipt is None and self.conn.their_state is h11.IDLE:  # a next request's first byte
                self._receipt = self.loop.call_later(timeout, self._receipt_expired)
            super().data_received(data)
            if self.transport.get_protocol() is not self or self.conn.their_state not in (h11.IDLE, h11.SEND_BODY):
                self._disarm()  # upgraded to a WebSocket, or received whole (DONE, MUST_CLOSE) or failed

        def connection_lost(self, exc):
            self._disarm()
            super().connection_lost(exc)

        def _disarm(self) -> None:
            if self._receipt is not None:
                self._receipt.cancel()
                self._receipt = None

        def _receipt_expired(self) -> None:
            self._receipt = None
            if self.conn.their_state in (h11.IDLE, h11.SEND_BODY) and not self.transport.is_closing():
                log.info(json.dumps({"time": round(time.time(), 3), "event": "request_timeout", "seconds": timeout,
                                     "client": self.client[0] if self.client else None}))
                self.transport.close()

    return DeadlineH11Protocol


def _ws_protocol(send_buffer: int):
    """uvicorn's WebSocket protocol (wsproto) with the connection's kernel send buffer capped at
    ``send_buffer`` bytes (:class:`vsynth.live.LiveLimits`): a live reader that falls behind holds
    the synthesis within a few hundred ms of frames."""
    import socket

    from uvicorn.protocols.websockets.wsproto_impl import WSProtocol

    class BoundedWSProtocol(WSProtocol):
        def connection_made(self, transport):
            sock = transport.get_extra_info("socket")
            if sock is not None:
                sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, send_buffer)
            super().connection_made(transport)

    return BoundedWSProtocol

