"""Live synthesis on the service (issue 43): the WebSocket ``/v1/live`` that streams AAM frames as a
:class:`vsynth.api.Stream` makes them, the face model that the browser draws them with, and the
page ``/live``.

The protocol, JSON text messages. The server says first::

    {"type": "ready", "system": "D_stream", "rate": 100, "dim": 30, "lookahead_ms": 160, ...}

The client starts an utterance with typed text, or with phone timings that come in pieces::

    {"type": "text", "text": "Call me at three.", "pace": true, "send": ["aam", "landmarks"]}
    {"type": "phones", "phones": [[0, 0.2, "sil"], [0.2, 0.3, "k"], ...], "words": [[0.2, 0.6, "call"]],
     "final": false, "pace": false}          (more "phones" messages; the last one "final": true)

or with the sound itself, for the package's live acoustic model (issue 45: no phones; at most 100 ms of
look-ahead), 16 kHz mono int16 little-endian samples in base64, in chunks of any size::

    {"type": "audio", "samples": "<base64>", "final": false}     (more "audio"; the last "final": true)

and the server answers (for typed text, first the timings the duration model gave it) with frames
as they become final, then the utterance's end::

    {"type": "timing", "phones": [[0, 0.25, "sil"], ...], "words": [[0.25, 0.61, "call"], ...]}
    {"type": "frames", "start": 0, "aam": [[30 floats], ...], "landmarks": [[[x, y] * 34], ...]}
    {"type": "end", "frames": 312, "warnings": []}

With ``pace`` the frames go out in time with the stream's clock (frame k not before k / rate s
after the first, less ``prebuffer_s``), as a player reading them against its audio clock needs
them; without, as fast as they are made. The client may send ``{"type": "stop"}`` to end the
utterance early, or close whenever it likes. Anything wrong is answered by
``{"type": "error", "error": "..."}`` and a close: 1007 (a message that is not a JSON object of a
known type, phones out of order or overlapping, bad text), 1009 (a message or text over the
limit), 1008 (the API key, a client that reads too slowly or says nothing for ``idle_s``), 1013
(the service is at its capacity of streams). Back-pressure: the server waits for each message to
be taken by the connection before it makes more frames (a slow reader holds the synthesis, not
memory), and closes a connection whose reader has not taken a message for ``send_timeout_s``.
"""

from __future__ import annotations

import asyncio
import base64
import json
import time
from dataclasses import dataclass
from importlib import resources

import numpy as np

WEB = "vsynth.web"  # the page and its script (package data)


@dataclass
class LiveLimits:
    max_message: int = 64 * 1024  # bytes of one client message
    max_text: int = 1000  # characters of typed text
    max_phones: int = 1000  # phones of one utterance (about 100 s of speech)
    max_audio_s: float = 600.0  # seconds of audio of one utterance
    idle_s: float = 30.0  # seconds a client may say nothing while no utterance is playing
    send_timeout_s: float = 10.0  # seconds a message may wait for a slow reader
    prebuffer_s: float = 0.3  # how far ahead of the clock paced frames go out
    max_streams: int = 16  # connections at once
    # bytes the kernel may hold for a reader (vsynth.service's WebSocket protocol sets the socket's
    # SO_SNDBUF): frames a reader has not taken then wait here, a few hundred ms of them, and
    # back-pressure reaches the synthesis at once, not seconds later with megabytes in the kernel
    socket_buffer: int = 64 * 1024


def _b64(a: np.ndarray, dtype) -> str:
    return base64.b64encode(np.ascontiguousarray(a, dtype).tobytes()).decode("ascii")


def face_model(synth) -> dict:
    """What the browser's renderer needs, once: the AAM (its combined, shape and texture modes),
    the mesh and the texture's layout in the reference frame, the speaker background's pose and
    colour correction, as :class:`vsynth.aam.render.Renderer` paints them. Arrays are little-endian
    base64 (float32, int32)."""
    renderer, background, info = synth._renderer
    m = renderer.model
    w = m.warp
    return {
        "format": "vsynth-face 1",
        "dim": int(m.dim), "num_shape": int(m.num_shape), "num_texture": int(m.num_texture),
        "channels": int(m.channels), "shape_weight": float(m.shape_weight),
        "combined_mean": _b64(m.combined_mean, "<f8"), "combined_modes": _b64(m.combined_modes, "<f8"),
        "mean_shape": _b64(m.mean_shape, "<f8"), "shape_modes": _b64(m.shape_modes, "<f8"),
        "margin": _b64(m.margin, "<f8"), "num_vertices": int(len(m.margin)),
        "triangles": _b64(w.triangles, "<i4"), "num_triangles": int(len(w.triangles)),
        "ref_vertices": _b64(w.ref_vertices, "<f8"),
        "texture_mean": _b64(m.texture_mean, "<f4"), "texture_modes": _b64(m.texture_modes, "<f4"),
        "pixel_rows": _b64(w.pixel_rows, "<i4"), "pixel_cols": _b64(w.pixel_cols, "<i4"),
        "num_pixels": int(w.num_pixels), "ref_height": int(w.height), "ref_width": int(w.width),
        "base": _b64(renderer.base, "<f4"),
        "gain": [float(g) for g in renderer.gain], "offset": [float(o) for o in renderer.offset],
        "feather": float(renderer.feather),
        "pose": [float(v) for v in info["pose"]],
        "width": int(background.shape[1]), "height": int(background.shape[0]),
        "rate": float(synth.rate), "frame_rate": float(info["frame_rate"]),
        "speaker": synth.package.manifest["speaker"],
    }


def web_file(name: str) -> bytes:
    return resources.files(WEB).joinpath(name).read_bytes()


class _Gone(Exception):
    """The client went away while a message was going out."""


class _Close(Exception):
    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code, self.message = code, message


def _parse(raw: str, limits: LiveLimits) -> dict:
    if len(raw.encode("utf-8", "surrogatepass")) > limits.max_message:
        raise _Close(1009, f"a message of over {limits.max_message} bytes")
    try:
        msg = json.loads(raw)
    except ValueError as e:
        raise _Close(1007, f"not JSON: {e}") from None
    if not isinstance(msg, dict) or msg.get("type") not in ("text", "phones", "audio", "stop"):
        raise _Close(1007, "expected a JSON object with type text, phones, audio or stop")
    return msg


def _live_acoustic(synth) -> dict | None:
    """What the ready message says of the package's live acoustic model (None: no audio messages)."""
    info = synth.package.manifest.get("acoustic", {})
    live = [n for n, v in info.items() if v.get("live")]
    if not live:
        return None
    return {"model": live[0], "sample_rate": 16000, "lookahead_ms": info[live[0]].get("lookahead_ms")}


def _samples(msg: dict) -> np.ndarray:
    """The int16 samples of an audio message (base64 of 16 kHz mono int16 little-endian)."""
    data = msg.get("samples", "")
    if not isinstance(data, str):
        raise _Close(1007, "samples: base64 of 16 kHz mono int16 little-endian audio")
    try:
        raw = base64.b64decode(data, validate=True)
    except ValueError:
        raise _Close(1007, "samples: not base64") from None
    if len(raw) % 2:
        raise _Close(1007, "samples: an odd number of bytes (int16 samples expected)")
    return np.frombuffer(raw, "<i2").astype(np.int16)


def _rows(x, what: str) -> list:
    if not isinstance(x, list) or not all(isinstance(r, list) and len(r) == 3 for r in x):
        raise _Close(1007, f"{what}: expected a list of [start, end, symbol]")
    for r in x:
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in r[:2]) \
                or not isinstance(r[2], str):
            raise _Close(1007, f"{what}: [start, end, symbol] with numbers and a string, got {r!r}")
    return x


class LiveSession:
    """One connection: utterances one after another, each a :class:`vsynth.api.Stream` whose frames go
    out as they become final. ``run_sync`` runs the synthesis off the event loop (a thread)."""

    def __init__(self, ws, synth, limits: LiveLimits, run_sync, log):
        self.ws, self.synth, self.limits, self.run_sync, self.log = ws, synth, limits, run_sync, log
        self.sent_frames = 0

    async def send(self, msg: dict) -> None:
        from starlette.websockets import WebSocketDisconnect

        try:
            await asyncio.wait_for(self.ws.send_text(json.dumps(msg, separators=(",", ":"))),
                                   self.limits.send_timeout_s)
        except asyncio.TimeoutError:
            raise _Close(1008, f"the client has not read for {self.limits.send_timeout_s:g} s") from None
        except (WebSocketDisconnect, RuntimeError, ConnectionError, OSError):
            raise _Gone from None

    async def _read(self) -> None:
        """The connection's reader: each client message parsed into ``self.inbox`` (a _Close for a bad
        one, None when the client closed). The inbox is small: a client that sends faster than the
        synthesis takes its messages waits (TCP's flow control), it does not fill memory."""
        from starlette.websockets import WebSocketDisconnect

        while True:
            try:
                msg = await self.ws.receive()
            except (WebSocketDisconnect, RuntimeError):
                await self.inbox.put(None)
                return
            if msg["type"] == "websocket.disconnect":
                await self.inbox.put(None)
                return
            if msg.get("text") is None:
                await self.inbox.put(_Close(1007, "binary messages are not part of the protocol; send JSON text"))
                return
            try:
                await self.inbox.put(_parse(msg["text"], self.limits))
            except _Close as e:
                await self.inbox.put(e)
                return

    async def receive(self, timeout: float | None) -> dict:
        """The next message (raises _Gone where the client closed, _Close for a bad one or none
        within ``timeout`` s)."""
        try:
            msg = await asyncio.wait_for(self.inbox.get(), timeout)
        except asyncio.TimeoutError:
            raise _Close(1008, f"no message for {timeout:g} s") from None
        return _checked(msg)

    async def run(self) -> None:
        self.inbox: asyncio.Queue = asyncio.Queue(maxsize=8)
        reader = asyncio.ensure_future(self._read())
        try:
            await self._run()
        finally:
            reader.cancel()

    async def _run(self) -> None:
        s = self.synth
        await self.send({"type": "ready", "system": s.system, "rate": s.rate, "dim": int(s.trained.stats[
            "outputs_mean"].shape[0] // 3), "lookahead_ms": s.trained.system.lookahead_ms,
            "speaker": s.package.manifest["speaker"], "limits": {"max_text": self.limits.max_text,
                                                                  "max_message": self.limits.max_message},
            "audio": _live_acoustic(s)})
        while True:
            msg = await self.receive(self.limits.idle_s)
            if msg["type"] != "stop":  # a stop between utterances: nothing to stop
                await self.utterance(msg)

    async def utterance(self, first: dict) -> None:
        """One utterance from its first message (raises _Gone where the client went away)."""
        from vsynth.api import InputError

        send = first.get("send", ["aam"])
        if not isinstance(send, list) or not set(send) <= {"aam", "landmarks"} or not send:
            raise _Close(1007, "send: a list of aam, landmarks")
        pace = bool(first.get("pace", False))
        t0 = time.perf_counter()
        clock_start = None  # when the first frame went out (the paced stream's clock)
        sent = 0  # the utterance's frames sent

        async def emit(frames: np.ndarray) -> None:
            nonlocal clock_start, sent
            for k in range(0, len(frames), 10):  # 10 frames a message: 100 ms at 100 fps
                block = frames[k : k + 10]
                start = sent
                if pace:
                    if clock_start is None:
                        clock_start = time.perf_counter()
                    due = clock_start + start / self.synth.rate - self.limits.prebuffer_s
                    wait = due - time.perf_counter()
                    if wait > 0:
                        await asyncio.sleep(wait)
                msg = {"type": "frames", "start": start}
                if "aam" in send:
                    msg["aam"] = np.round(block.astype(float), 5).tolist()
                if "landmarks" in send:
                    msg["landmarks"] = np.round(self.synth._to_points(block), 2).tolist()
                if start == 0:
                    msg["latency_ms"] = round(1000 * (time.perf_counter() - t0), 1)
                await self.send(msg)
                sent += len(block)
                self.sent_frames += len(block)

        def interrupted(msg) -> bool:
            """What the client said mid-utterance: True to stop it (stop); raises for anything else."""
            msg = _checked(msg)
            if msg["type"] == "stop":
                return True
            if msg["type"] == "text" or first["type"] == "text" or msg["type"] != first["type"]:
                raise _Close(1007, f"a {msg['type']} message in the middle of an utterance (one at a time)")
            return False

        warnings: list[str] = []
        try:
            if first["type"] == "text":
                text = first.get("text")
                if not isinstance(text, str) or not text.strip():
                    raise _Close(1007, "text: a non-empty string")
                if len(text) > self.limits.max_text:
                    raise _Close(1009, f"text: {len(text)} characters; at most {self.limits.max_text}")
                timing: dict = {}
                gen = self.synth.stream_text(text, "live", lambda p, w: timing.update(phones=p, words=w))
                while True:
                    frames = await self.run_sync(lambda: next(gen, None))
                    if frames is None:
                        break
                    if timing.get("phones") is not None:  # once, before the first frames
                        rows = lambda xs: [[round(x.start, 3), round(x.end, 3), x.symbol] for x in xs]  # noqa: E731
                        await self.send({"type": "timing", "phones": rows(timing["phones"]),
                                         "words": rows(timing["words"])})
                        timing["phones"] = None
                    await emit(frames)
                    if not self.inbox.empty() and interrupted(self.inbox.get_nowait()):
                        break
            elif first["type"] == "audio":
                from vsynth.acoustic.features import AudioInputError
                from vsynth.package import PackageError

                try:
                    stream = self.synth.listen()
                except PackageError as e:
                    raise _Close(1007, f"audio: {e}") from None
                msg, heard = first, 0
                while True:
                    samples = _samples(msg)
                    heard += len(samples)
                    if heard > self.limits.max_audio_s * 16000:
                        raise _Close(1009, f"over {self.limits.max_audio_s:g} s of audio in one utterance")
                    final = bool(msg.get("final", False))
                    await emit(await self.run_sync(lambda: stream.push(samples)))
                    if final:
                        break
                    msg = await self.receive(self.limits.idle_s)
                    if interrupted(msg):
                        break
                try:
                    await emit(await self.run_sync(stream.finish))
                except AudioInputError as e:
                    raise _Close(1007, f"audio: {e}") from None
            else:
                stream = self.synth.stream("live")
                msg = first
                phones_seen = 0
                while True:
                    phones, words = _rows(msg.get("phones", []), "phones"), _rows(msg.get("words", []), "words")
                    phones_seen += len(phones)
                    if phones_seen > self.limits.max_phones:
                        raise _Close(1009, f"over {self.limits.max_phones} phones in one utterance")
                    final = bool(msg.get("final", False))
                    frames = await self.run_sync(lambda: stream.push(phones, words, final))
                    await emit(frames)
                    if final:
                        break
                    msg = await self.receive(self.limits.idle_s)
                    if interrupted(msg):
                        break
                if not stream.final and stream.phones:
                    await emit(await self.run_sync(stream.finish))
                warnings = stream.warnings
        except InputError as e:
            raise _Close(1007, str(e)) from None
        await self.send({"type": "end", "frames": sent, "warnings": warnings,
                         "seconds": round(time.perf_counter() - t0, 3)})


def _checked(msg):
    """A message from the inbox, or the exception it stands for."""
    if msg is None:
        raise _Gone
    if isinstance(msg, _Close):
        raise msg
    return msg


async def serve_live(ws, synth, limits: LiveLimits, run_sync, log, counter: dict, api_key: str | None) -> None:
    """The WebSocket handler: accept, check the key and the capacity, run the session, close."""
    import secrets

    from starlette.websockets import WebSocketState

    await ws.accept()
    t0 = time.perf_counter()
    code, reason, session = 1000, "", None
    counter["open"] += 1
    try:
        if api_key is not None:
            given = ws.query_params.get("key") or ws.headers.get("x-api-key", "")
            if not secrets.compare_digest(given.encode(), api_key.encode()):
                raise _Close(1008, "missing or wrong API key (query key= or header X-API-Key)")
        if counter["open"] > limits.max_streams:
            raise _Close(1013, f"the service holds {limits.max_streams} live streams; try again")
        session = LiveSession(ws, synth, limits, run_sync, log)
        await session.run()
    except _Gone:
        code, reason = 1001, "the client went away"
    except _Close as e:
        code, reason = e.code, e.message
        if ws.client_state == WebSocketState.CONNECTED:
            try:
                await asyncio.wait_for(ws.send_text(json.dumps({"type": "error", "error": e.message})), 2.0)
            except Exception:  # noqa: BLE001 - the client may be gone already
                pass
    except Exception as e:  # noqa: BLE001 - a server error: logged, the connection closed with 1011
        code, reason = 1011, f"internal error: {type(e).__name__}: {e}"
    finally:
        counter["open"] -= 1
        if ws.client_state == WebSocketState.CONNECTED:
            try:  # a reader that takes nothing takes no close either: the server lets go after 2 s
                await asyncio.wait_for(ws.close(code, reason[:120]), 2.0)
            except Exception:  # noqa: BLE001 - gone, or not reading
                pass
        log(json.dumps({"time": round(time.time(), 3), "path": "/v1/live", "close": code, "reason": reason,
                        "frames": session.sent_frames if session else 0,
                        "ms": round(1000 * (time.perf_counter() - t0), 1)}))
