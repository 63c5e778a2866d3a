"""The A/B test's web application (Flask): an anonymous viewer starts the test, is shown their
pairs one at a time (two videos side by side that play together with the original audio, replayed
as often as wanted), must answer left or right (or "no preference" where the test allows it), sees
their progress, and can close the tab and come back where they left off (a cookie, or their resume
link). A results page and a CSV export show whatever votes exist.

Only the videos of the test definition are served, by their SHA-256; votes are JSON requests of at
most MAX_BODY bytes, checked against the viewer's assignments in the store (see store.py for the
statuses). ``create_app`` returns the WSGI app; bin/abtest_serve.py serves it with waitress."""

from __future__ import annotations

import io
import logging
import os
import re
from dataclasses import dataclass
from pathlib import Path

from flask import Flask, Response, abort, jsonify, make_response, redirect, render_template, request, send_file

from vsynth.abtest import analysis
from vsynth.abtest.definition import Definition, sha256_file
from vsynth.abtest.store import Store, StoreError, to_csv

COOKIE = "vsynth_viewer"
MAX_BODY = 2048  # bytes: a vote is a few dozen
SHA = re.compile(r"^[0-9a-f]{64}$")
log = logging.getLogger("vsynth.abtest")


@dataclass
class Settings:
    n_pairs: int = 20  # pairs per viewer
    attention: int = 0  # attention checks per viewer (the real video beside a system)
    allow_none: bool = False  # offer "no preference"
    require_play: bool = True  # answers open only after the pair has played through once
    admin_key: str | None = None  # where set, /results and /export.csv need ?key=<it>
    exclude_failed: bool = True  # the analysis leaves out viewers who failed an attention check

    def check(self) -> None:
        if self.n_pairs < 1:
            raise ValueError(f"pairs per viewer must be at least 1, got {self.n_pairs}")
        if self.attention < 0:
            raise ValueError(f"attention checks must be 0 or more, got {self.attention}")


def create_app(definition: Definition, db_path: str | os.PathLike, settings: Settings | None = None) -> Flask:
    settings = settings or Settings()
    settings.check()
    if settings.attention and not definition.has_reference:
        raise ValueError(f"{definition.path}: attention checks need the real videos (package with --reference true)")
    store = Store(db_path, definition, settings.n_pairs, settings.attention)
    stats = {sha: _stat(v.path) for sha, v in definition.by_hash.items()}
    app = Flask(__name__)
    app.config["MAX_CONTENT_LENGTH"] = MAX_BODY

    def current_viewer() -> int:
        return store.viewer(request.cookies.get(COOKIE))

    def api_error(status: int, message: str):
        return make_response(jsonify(error=message), status)

    @app.errorhandler(StoreError)
    def store_error(e: StoreError):
        if request.path.startswith("/api/"):
            return api_error(e.status, str(e))
        return make_response(render_template("message.html", title="Not possible", message=str(e)), e.status)

    @app.errorhandler(413)
    def too_large(e):
        return api_error(413, f"request body over {MAX_BODY} bytes")

    @app.errorhandler(404)
    def not_found(e):
        if request.path.startswith("/api/") or request.path.startswith("/video/"):
            return api_error(404, "not found")
        return make_response(render_template("message.html", title="Not found", message="No such page."), 404)

    @app.errorhandler(405)
    def not_allowed(e):
        return api_error(405, f"{request.method} is not allowed on {request.path}")

    @app.after_request
    def headers(resp: Response):
        resp.headers.setdefault("X-Content-Type-Options", "nosniff")
        resp.headers.setdefault("Referrer-Policy", "no-referrer")
        if resp.mimetype == "text/html":
            resp.headers.setdefault("Cache-Control", "no-store")
        return resp

    @app.get("/")
    def start():
        progress = None
        try:
            viewer = current_viewer()
            progress = store.progress(viewer)
        except StoreError:
            pass
        n_pairs = min(settings.n_pairs, len(definition.sentences))
        return render_template(
            "start.html", name=definition.name, settings=settings, progress=progress, n_pairs=n_pairs
        )

    @app.post("/start")
    def begin():
        _, token = store.new_viewer()
        resp = redirect("/trial", code=303)
        _set_cookie(resp, token)
        return resp

    @app.get("/resume/<token>")
    def resume(token: str):
        store.viewer(token)  # 403 for a forged one
        resp = redirect("/trial", code=303)
        _set_cookie(resp, token)
        return resp

    @app.get("/trial")
    def trial():
        token = request.cookies.get(COOKIE)
        if not token:
            return redirect("/", code=303)
        viewer = store.viewer(token)
        t, done, total = store.next_trial(viewer)
        if t is None:
            return redirect("/done", code=303)
        return render_template(
            "trial.html", t=t, number=done + 1, total=total, settings=settings, token=token, name=definition.name
        )

    @app.get("/api/next")
    def api_next():
        viewer = current_viewer()
        t, done, total = store.next_trial(viewer)
        if t is None:
            return jsonify(done=done, total=total, trial=None)
        return jsonify(
            done=done,
            total=total,
            trial={
                "position": t["position"],
                "left": f"/video/{t['left_sha256']}.mp4",
                "right": f"/video/{t['right_sha256']}.mp4",
            },
        )

    @app.post("/api/vote")
    def api_vote():
        if not request.is_json:
            return api_error(415, "a vote is a JSON object (Content-Type: application/json)")
        body = request.get_json(silent=True)
        if not isinstance(body, dict):
            return api_error(400, "malformed vote: the body is not a JSON object")
        viewer = current_viewer()
        position, choice, plays = body.get("position"), body.get("choice"), body.get("plays", 0)
        if type(position) is not int or position < 0:
            return api_error(400, "malformed vote: position must be a non-negative integer")
        if type(plays) is not int or not 0 <= plays <= 10000:
            return api_error(400, "malformed vote: plays must be an integer from 0 to 10000")
        allowed = ("left", "right", "none") if settings.allow_none else ("left", "right")
        if choice not in allowed:
            return api_error(400, f"malformed vote: choice must be one of {', '.join(allowed)}")
        store.vote(viewer, position, choice, plays)
        return jsonify(ok=True, next="/trial")

    @app.get("/video/<name>")
    def video(name: str):
        sha = name[:-4] if name.endswith(".mp4") else name
        if not SHA.match(sha) or sha not in definition.by_hash:
            abort(404)  # only the definition's files, by hash: no path reaches the file system
        v = definition.by_hash[sha]
        if _stat(v.path) != stats[sha]:
            if not v.path.is_file() or sha256_file(v.path) != sha:
                log.error("video %s changed after the test started: not served", v.path)
                return api_error(410, "this video changed after the test started; the test must be packaged again")
            stats[sha] = _stat(v.path)
        resp = send_file(v.path, mimetype="video/mp4", conditional=True, etag=sha, max_age=3600)
        return resp

    @app.get("/done")
    def done():
        return render_template("done.html", name=definition.name)

    def admin():
        if settings.admin_key and request.args.get("key") != settings.admin_key:
            abort(make_response(render_template("message.html", title="Forbidden", message="Wrong key."), 403))

    def result() -> dict:
        return analysis.analyse(store.rows(), definition.pairs, settings.exclude_failed, definition.reference or "")

    @app.get("/results")
    def results():
        admin()
        key = f"?key={settings.admin_key}" if settings.admin_key else ""
        texts = {s.utt: s.text for s in definition.sentences}
        return render_template(
            "results.html", r=result(), counts=store.counts(), name=definition.name, key=key, texts=texts
        )

    @app.get("/results/plot.png")
    def results_plot():
        admin()
        buf = io.BytesIO()
        analysis.plot(result(), buf, definition.name)
        return Response(buf.getvalue(), mimetype="image/png")

    @app.get("/export.csv")
    def export():
        admin()
        resp = Response(to_csv(store.rows()), mimetype="text/csv")
        resp.headers["Content-Disposition"] = "attachment; filename=votes.csv"
        return resp

    return app


def _set_cookie(resp: Response, token: str) -> None:
    resp.set_cookie(COOKIE, token, max_age=60 * 60 * 24 * 30, httponly=True, samesite="Lax", path="/")


def _stat(path: Path) -> tuple | None:
    try:
        st = path.stat()
    except OSError:
        return None
    return (st.st_size, st.st_mtime_ns)
