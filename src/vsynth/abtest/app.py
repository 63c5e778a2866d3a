"""A viewing test's web application (Flask), for the three modes of a test definition:

- ``ab``: an anonymous viewer is shown pairs one at a time (two videos side by side that play
  together with the original audio, replayed as often as wanted) and answers left or right (or "no
  preference" where the test allows it);
- ``mos``: one video at a time, rated 5 (Excellent) to 1 (Bad); the real recording is among them;
- ``intelligibility``: one video at a time with noisy audio, played once; the viewer picks the
  letter, then the digit they heard.

Each viewer sees their progress and can close the tab and come back (a cookie, or their resume
link). A results page and a CSV export show whatever votes exist, behind the admin key.

The rules, on the server: only the definition's videos are served, by their SHA-256, each one
re-hashed before it is served; a trial whose video changed says which trial is unavailable. The
page reports each start and end of playback (``/api/played``) and a vote is taken only once the
trial has been played through on the server's clock (``Settings.require_play``). Every
state-changing request (start, resume, playback, vote) carries the CSRF token of its page (a
cookie matched by a header or form field; cross-site requests are refused), cookies are SameSite
and, behind TLS or with ``secure_cookies``, Secure; pages cannot be framed (CSP frame-ancestors,
X-Frame-Options) and run no inline script. New viewers are rate-limited per client and overall;
errors are JSON (the API) or a short page, never a traceback. ``create_app`` returns the WSGI app;
bin/abtest_serve.py serves it with vsynth.abtest.server."""

from __future__ import annotations

import collections
import hashlib
import io
import json
import logging
import math
import os
import re
import secrets
import threading
import time
from dataclasses import dataclass
from urllib.parse import quote, urlsplit

from flask import Flask, Response, abort, jsonify, make_response, redirect, render_template, request
from markupsafe import Markup, escape
from werkzeug.exceptions import HTTPException

from vsynth.abtest import analysis
from vsynth.abtest.definition import GRID_DIGITS, GRID_LETTERS, Definition
from vsynth.abtest.store import Store, StoreError, to_csv

COOKIE = "vsynth_viewer"
CSRF_COOKIE = "vsynth_csrf"
MAX_BODY = 2048  # bytes: a vote is a few dozen
MAX_POSITION = 100_000
SHA = re.compile(r"^[0-9a-f]{64}$")
KEY = re.compile(r"^[A-Za-z0-9_-]{16,128}$")  # URL-safe: no escaping in links
CSP = (
    "default-src 'self'; script-src 'self'; style-src 'self' 'unsafe-inline'; img-src 'self' data:; "
    "media-src 'self'; connect-src 'self'; frame-ancestors 'none'; form-action 'self'; base-uri 'none'"
)
QUESTION = {
    "ab": "In which video do the lips match the voice better?",
    "mos": "How well do the lips match the voice?",
    "intelligibility": "Which letter, and then which digit, did the speaker say?",
}
RATINGS = [(5, "Excellent"), (4, "Good"), (3, "Fair"), (2, "Poor"), (1, "Bad")]
log = logging.getLogger("vsynth.abtest")


@dataclass
class Settings:
    n_pairs: int = 20  # trials per viewer (A/B: pairs; MOS: sentences, each under every system; intelligibility)
    attention: int = 0  # attention checks per viewer (A/B: the real video beside a system; intelligibility: clean)
    allow_none: bool = False  # offer "no preference" (A/B)
    require_play: bool = True  # a vote needs a play-through the server saw
    admin_key: str | None = None  # where set, /results and /export.csv need ?key=<it> (or X-Admin-Key)
    open_results: bool = False  # serve the results without a key on a public address
    public: bool = False  # listening on a non-loopback address
    exclude_failed: bool = True  # the analysis leaves out flagged viewers
    secure_cookies: bool = False  # Secure cookies even where the request does not look like TLS
    client_viewers: int = 10  # new viewers one client may start per client_window seconds (0: no limit)
    client_window: float = 600.0
    viewers_per_minute: int = 60  # new viewers overall (0: no limit)

    def check(self) -> None:
        if self.n_pairs < 1:
            raise ValueError(f"trials per viewer must be at least 1, got {self.n_pairs}")
        if self.attention < 0:
            raise ValueError(f"attention checks must be 0 or more, got {self.attention}")
        if self.admin_key is not None and not KEY.match(self.admin_key):
            what = "an empty admin key" if not self.admin_key else "this admin key"
            raise ValueError(
                f"{what} is refused: a key is 16 to 128 URL-safe characters (letters, digits, - and _); make one "
                "with: python -c 'import secrets; print(secrets.token_urlsafe(24))'"
            )
        if self.public and self.admin_key is None and not self.open_results:
            raise ValueError(
                "the results would be open to anyone on a public address: give --admin-key (or "
                "VSYNTH_ABTEST_ADMIN_KEY), or --open-results to serve them without one"
            )


class RateLimit:
    """At most ``n`` events per ``window`` seconds per key (a sliding window); 0 is no limit."""

    def __init__(self, n: int, window: float):
        self.n, self.window = n, window
        self.events: dict[str, collections.deque] = collections.defaultdict(collections.deque)
        self.lock = threading.Lock()

    def take(self, key: str, now: float | None = None) -> float:
        """0 where the event is allowed (and counted), else the seconds until it would be."""
        if self.n <= 0:
            return 0.0
        now = time.monotonic() if now is None else now
        with self.lock:
            q = self.events[key]
            while q and q[0] <= now - self.window:
                q.popleft()
            if len(q) >= self.n:
                return q[0] + self.window - now
            q.append(now)
            if len(self.events) > 100_000:  # forget idle clients
                for k in [k for k, d in self.events.items() if not d or d[-1] <= now - self.window][:50_000]:
                    del self.events[k]
            return 0.0


def create_app(definition: Definition, db_path: str | os.PathLike, settings: Settings | None = None) -> Flask:
    settings = settings or Settings()
    settings.check()
    mode = definition.mode
    if settings.attention and not definition.has_reference:
        raise ValueError(f"{definition.path}: attention checks need the real videos (package with --reference true)")
    if settings.require_play:
        missing = [s.utt for s in definition.sentences for v in s.videos.values() if not v.duration]
        if missing:
            raise ValueError(
                f"{definition.path}: no duration for a video of {missing[0]}: the play-through rule needs every "
                "video's (package the test again, or serve with --no-require-play)"
            )
    store = Store(db_path, definition, settings.n_pairs, settings.attention)
    app = Flask(__name__, static_folder="static", static_url_path="/static")
    app.config["MAX_CONTENT_LENGTH"] = MAX_BODY
    per_client = RateLimit(settings.client_viewers, settings.client_window)
    overall = RateLimit(settings.viewers_per_minute, 60.0)
    texts = {s.utt: s.text for s in definition.sentences}

    # helpers
    def is_api() -> bool:
        return request.path.startswith("/api/") or request.path.startswith("/video/")

    def api_error(status: int, message: str):
        return make_response(jsonify(error=message), status)

    def page_error(status: int, title: str, message: str):
        return make_response(
            render_template("message.html", title=title, message=message, name=definition.name), status
        )

    def error(status: int, message: str, title: str = "Not possible"):
        if is_api() or (request.method == "POST" and request.is_json):
            return api_error(status, message)
        return page_error(status, title, message)

    def client() -> str:
        return request.remote_addr or ""

    def secure() -> bool:
        return settings.secure_cookies or request.is_secure

    def csrf_token() -> str:
        token = request.cookies.get(CSRF_COOKIE, "")
        if not re.fullmatch(r"[A-Za-z0-9_-]{32,64}", token):
            token = getattr(request, "_new_csrf", None) or secrets.token_urlsafe(32)
            request._new_csrf = token
        return token

    def check_csrf() -> None:
        """Refuse a state-changing request from another site, or without its page's token."""
        site = request.headers.get("Sec-Fetch-Site")  # what a browser says of the request's origin
        if site and site not in ("same-origin", "none"):
            abort(api_error(403, f"cross-site request refused (Sec-Fetch-Site: {site})"))
        origin = request.headers.get("Origin")
        if not site and origin and (origin == "null" or urlsplit(origin).netloc != request.host):
            abort(api_error(403, "cross-site request refused (its Origin is not this server)"))
        cookie = request.cookies.get(CSRF_COOKIE, "")
        sent = request.headers.get("X-CSRF-Token") or request.form.get("csrf", "")
        if not cookie or not secrets.compare_digest(cookie, sent):
            abort(error(403, "missing or wrong CSRF token: reload the test's page and try again", "Forbidden"))

    def current_viewer() -> int:
        return store.viewer(request.cookies.get(COOKIE))

    def json_body() -> dict:
        if not request.is_json:
            abort(api_error(415, "the body must be a JSON object (Content-Type: application/json)"))
        raw = request.get_data(cache=False)
        try:
            body = json.loads(raw)
        except (ValueError, RecursionError):
            abort(api_error(400, "malformed request: the body is not valid JSON"))
        if not isinstance(body, dict):
            abort(api_error(400, "malformed request: the body is not a JSON object"))
        return body

    def position_of(body: dict) -> int:
        position = body.get("position")
        if type(position) is not int or not 0 <= position < MAX_POSITION:
            abort(api_error(400, f"malformed request: position must be an integer from 0 to {MAX_POSITION - 1}"))
        return position

    def verified(sha: str) -> bytes | None:
        """The bytes of a definition's video, read and hashed now (None where they no longer match)."""
        v = definition.by_hash[sha]
        try:
            data = v.path.read_bytes()
        except OSError:
            return None
        return data if hashlib.sha256(data).hexdigest() == sha else None

    # errors and headers
    @app.errorhandler(StoreError)
    def store_error(e: StoreError):
        return error(e.status, str(e))

    @app.errorhandler(HTTPException)
    def http_error(e: HTTPException):
        if e.code == 413:
            return api_error(413, f"request body over {MAX_BODY} bytes")
        if e.code == 405:
            return error(405, f"{request.method} is not allowed on {request.path}", "Not allowed")
        if e.code == 404:
            return error(404, "not found" if is_api() else "No such page.", "Not found")
        return error(e.code or 400, e.description or e.name, e.name)

    @app.errorhandler(Exception)
    def internal_error(e: Exception):
        log.exception("internal error on %s %s", request.method, request.path)  # the traceback: the log only
        return error(500, "internal error (logged on the server)", "Server error")

    @app.after_request
    def headers(resp: Response):
        h = resp.headers
        h.setdefault("X-Content-Type-Options", "nosniff")
        h.setdefault("Referrer-Policy", "same-origin")  # no-referrer would make a form's Origin "null"
        h.setdefault("X-Frame-Options", "DENY")
        h.setdefault("Content-Security-Policy", CSP)
        h.setdefault("Cross-Origin-Opener-Policy", "same-origin")
        h.setdefault("Cross-Origin-Resource-Policy", "same-origin")
        if resp.mimetype in ("text/html", "application/json", "text/csv"):
            h.setdefault("Cache-Control", "no-store")
        if secure():
            h.setdefault("Strict-Transport-Security", "max-age=31536000")
        fresh = getattr(request, "_new_csrf", None)
        if fresh or (resp.mimetype == "text/html" and not request.cookies.get(CSRF_COOKIE)):
            resp.set_cookie(CSRF_COOKIE, csrf_token(), httponly=True, samesite="Strict", secure=secure(), path="/")
        return resp

    @app.context_processor
    def page_context():
        return {"csrf": csrf_token, "name": definition.name, "mode": mode, "question": QUESTION[mode]}

    def set_viewer_cookie(resp: Response, token: str) -> None:
        resp.set_cookie(
            COOKIE, token, max_age=60 * 60 * 24 * 30, httponly=True, samesite="Lax", secure=secure(), path="/"
        )

    # pages
    def n_trials() -> int:
        n = min(settings.n_pairs, len(definition.sentences))
        if mode == "mos":
            return n * (len(definition.systems) + 1)
        return n + settings.attention

    def minutes() -> int:
        durations = [v.duration or 3.0 for s in definition.sentences for v in s.videos.values()]
        mean = sum(durations) / len(durations)
        plays, answer = {"ab": (2, 5.0), "mos": (1.5, 4.0), "intelligibility": (1, 8.0)}[mode]
        return max(1, math.ceil(n_trials() * (plays * mean + answer) / 60))

    @app.get("/")
    def start():
        progress = None
        try:
            progress = store.progress(current_viewer())
        except StoreError:
            pass
        n = min(settings.n_pairs, len(definition.sentences))
        return render_template(
            "start.html",
            settings=settings,
            progress=progress,
            n_pairs=n,
            n_trials=n_trials(),
            minutes=minutes(),
            n_systems=len(definition.systems) + 1,
        )

    @app.post("/start")
    def begin():
        check_csrf()
        who = store.keyed("client", client())
        for limit, what in ((per_client, who), (overall, "*")):
            wait = limit.take(what)
            if wait:
                log.warning("new viewer refused (rate limit%s)", " per client" if what != "*" else "")
                resp = error(
                    429,
                    f"too many new viewers{' from your address' if what != '*' else ''}; try again in "
                    f"{math.ceil(wait)} s",
                    "Please wait",
                )
                resp.headers["Retry-After"] = str(math.ceil(wait))
                return resp
        _, token = store.new_viewer(client(), request.headers.get("User-Agent", ""))
        resp = redirect("/trial", code=303)
        set_viewer_cookie(resp, token)
        return resp

    @app.get("/resume/<token>")
    def resume_page(token: str):
        viewer = store.viewer(token)  # 403 for a forged one
        done, total = store.progress(viewer)
        return render_template("resume.html", token=token, done=done, total=total)

    @app.post("/resume")
    def resume():
        check_csrf()
        token = request.form.get("token", "")
        store.viewer(token)
        resp = redirect("/trial", code=303)
        set_viewer_cookie(resp, token)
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
        for sha in (t["left_sha256"], t["right_sha256"]):
            if sha is not None and verified(sha) is None:
                log.error(
                    "trial %d of viewer %d (%s): a video changed after packaging: %s",
                    t["position"],
                    viewer,
                    t["utt"],
                    definition.by_hash[sha].path,
                )
                return page_error(
                    503,
                    "Trial unavailable",
                    f"Trial {done + 1} of {total} (sentence {t['utt']}) cannot be shown: one of its videos changed "
                    "after the test was packaged. The organiser has been told; please come back later (your answers "
                    "so far are saved).",
                )
        template = "trial.html" if mode == "ab" else "trial_one.html"
        return render_template(
            template,
            t=t,
            number=done + 1,
            total=total,
            settings=settings,
            token=token,
            ratings=RATINGS,
            letters=[x.upper() for x in GRID_LETTERS],
            digits=list(range(len(GRID_DIGITS))),
        )

    @app.get("/api/next")
    def api_next():
        viewer = current_viewer()
        t, done, total = store.next_trial(viewer)
        if t is None:
            return jsonify(done=done, total=total, trial=None)
        trial = {"position": t["position"], "duration": t["duration"], "left": f"/video/{t['left_sha256']}.mp4"}
        if t["right_sha256"]:
            trial["right"] = f"/video/{t['right_sha256']}.mp4"
        return jsonify(done=done, total=total, trial=trial)

    @app.post("/api/played")
    def api_played():
        check_csrf()
        body = json_body()
        viewer = current_viewer()
        position = position_of(body)
        event = body.get("event")
        if event not in ("start", "end"):
            return api_error(400, "malformed request: event must be start or end")
        return jsonify(ok=True, played_through=store.played(viewer, position, event))

    @app.post("/api/vote")
    def api_vote():
        check_csrf()
        body = json_body()
        viewer = current_viewer()
        position = position_of(body)
        correct = None
        if mode == "ab":
            choice = body.get("choice")
            allowed = ("left", "right", "none") if settings.allow_none else ("left", "right")
            if choice not in allowed:
                return api_error(400, f"malformed vote: choice must be one of {', '.join(allowed)}")
        elif mode == "mos":
            rating = body.get("rating")
            if type(rating) is not int or not 1 <= rating <= 5:
                return api_error(400, "malformed vote: rating must be an integer from 1 to 5")
            choice = str(rating)
        else:
            letter, digit = body.get("letter"), body.get("digit")
            if not isinstance(letter, str) or letter.lower() not in GRID_LETTERS:
                return api_error(400, "malformed answer: letter must be one of GRID's letters (a-z but w)")
            if not isinstance(digit, str) or digit not in [str(k) for k in range(10)]:
                return api_error(400, "malformed answer: digit must be 0 to 9")
            letter = letter.lower()
            kw = definition.by_utt[store.sentence_of(viewer, position)].keywords
            correct = int(letter == kw["letter"]) + int(digit == kw["digit"])
            choice = letter + digit
        store.vote(viewer, position, choice, require_play=settings.require_play, correct=correct)
        return jsonify(ok=True, next="/trial")

    @app.get("/video/<name>")
    def video(name: str):
        sha = name[:-4] if name.endswith(".mp4") else name
        if not SHA.match(sha) or sha not in definition.by_hash:
            abort(404)  # only the definition's files, by hash: no path reaches the file system
        data = verified(sha)
        if data is None:
            log.error("video %s changed after the test was packaged: not served", definition.by_hash[sha].path)
            return api_error(410, "this video changed after the test was packaged; the test must be packaged again")
        resp = Response(data, mimetype="video/mp4")
        resp.set_etag(sha)
        resp.headers["Cache-Control"] = "private, max-age=3600"
        return resp.make_conditional(request, accept_ranges=True, complete_length=len(data))

    @app.get("/favicon.ico")
    def favicon():
        return Response(status=204)

    @app.get("/done")
    def done():
        return render_template("done.html")

    def admin() -> str:
        """The key's query string for the result links ('' where results are open)."""
        if settings.admin_key is None:
            return ""
        sent = request.args.get("key") or request.headers.get("X-Admin-Key") or ""
        if not secrets.compare_digest(sent.encode(), settings.admin_key.encode()):
            abort(page_error(403, "Forbidden", "Wrong or missing key."))
        return "?key=" + quote(settings.admin_key, safe="")

    def result() -> dict:
        d = definition
        return analysis.analyse(
            store.rows(),
            d.pairs or None,
            settings.exclude_failed,
            d.reference or "",
            mode,
            d.systems,
            d.conditions,
            d.snrs,
        )

    @app.get("/results")
    def results():
        key = admin()
        r = result()
        if mode == "ab":
            return render_template("results.html", r=r, counts=store.counts(), key=key, texts=texts)
        return render_template(
            "results_other.html",
            body=markdown_html(analysis.markdown(r, definition.name, texts)),
            counts=store.counts(),
            key=key,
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


def markdown_html(md: str) -> Markup:
    """The analysis's Markdown (headings, paragraphs, list items and pipe tables) as HTML."""
    out, table = [], False
    for line in md.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if all(set(c) <= {"-"} for c in cells):
                continue
            if not table:
                out.append("<table>")
                table = True
                out.append("<tr>" + "".join(f"<th>{escape(c)}</th>" for c in cells) + "</tr>")
            else:
                out.append("<tr>" + "".join(f"<td>{escape(c)}</td>" for c in cells) + "</tr>")
            continue
        if table:
            out.append("</table>")
            table = False
        if line.startswith("#"):
            level = min(3, len(line) - len(line.lstrip("#")))
            out.append(f"<h{level}>{escape(line.lstrip('#').strip())}</h{level}>")
        elif line.startswith("- "):
            out.append(f"<p>{escape(line[2:])}</p>")
        elif line.strip():
            out.append(f'<p class="note">{escape(line)}</p>')
    if table:
        out.append("</table>")
    return Markup("\n".join(out))


def is_loopback(host: str) -> bool:
    import ipaddress

    if host in ("localhost", ""):
        return host == "localhost"
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False
