"""A viewing test's votes in SQLite (WAL mode, so the page's readers never wait on a writer, and
every committed vote survives a crash or a restart of the server). Three tables:

- ``viewers``: an anonymous viewer, their secret token (the cookie; never exported), seed, and
  keyed hashes of their client's address and browser (to see many viewers from one client);
- ``assignments``: the trials a viewer is to see (a pair, or one stimulus), in the order shown,
  with the videos' SHA-256 and duration, when each was first shown, the server's count of its
  plays and when it was played through (the page reports each start and end of playback);
- ``votes``: at most one per assignment (the primary key): the answer, the system it chose or
  rated, the keywords it got right (intelligibility), the plays and its time.

A vote is taken only for a trial assigned to that viewer, shown to them and (where the test
requires it) played through, once; the
errors carry the HTTP status the server answers with. Each call opens its own connection, so the
store can be shared by the server's threads."""

from __future__ import annotations

import contextlib
import csv
import hashlib
import hmac
import io
import secrets
import sqlite3
import time
from datetime import datetime, timezone
from pathlib import Path

from vsynth.abtest.assign import Trial, assign, viewer_seed
from vsynth.abtest.definition import Definition

SCHEMA_VERSION = "2"
SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS viewers (
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  token TEXT NOT NULL UNIQUE,
  seed INTEGER NOT NULL,
  created_at TEXT NOT NULL,
  client TEXT NOT NULL DEFAULT '',
  agent TEXT NOT NULL DEFAULT ''
);
CREATE TABLE IF NOT EXISTS assignments (
  viewer_id INTEGER NOT NULL REFERENCES viewers(id),
  position INTEGER NOT NULL,
  kind TEXT NOT NULL CHECK (kind IN ('test', 'attention')),
  utt TEXT NOT NULL,
  left_system TEXT NOT NULL,
  right_system TEXT,
  left_sha256 TEXT NOT NULL,
  right_sha256 TEXT,
  snr TEXT,
  duration REAL,
  assigned_at TEXT NOT NULL,
  first_shown_at TEXT,
  play_started REAL,
  plays INTEGER NOT NULL DEFAULT 0,
  played_through_at TEXT,
  PRIMARY KEY (viewer_id, position)
);
CREATE TABLE IF NOT EXISTS votes (
  viewer_id INTEGER NOT NULL,
  position INTEGER NOT NULL,
  choice TEXT NOT NULL,
  chosen TEXT,
  correct INTEGER,
  plays INTEGER NOT NULL DEFAULT 0,
  voted_at TEXT NOT NULL,
  PRIMARY KEY (viewer_id, position),
  FOREIGN KEY (viewer_id, position) REFERENCES assignments (viewer_id, position)
);
"""

EXPORT_COLUMNS = [
    "viewer",
    "client",
    "agent",
    "viewer_created_at",
    "position",
    "kind",
    "utt",
    "left_system",
    "right_system",
    "left_sha256",
    "right_sha256",
    "snr",
    "duration",
    "choice",
    "chosen",
    "correct",
    "plays",
    "first_shown_at",
    "played_through_at",
    "voted_at",
]
# a play-through: the end reported at least this share of the stimulus's duration after its start
# (less this many seconds for timer granularity); the page's synchronising of the two videos of a
# pair plays the right one at 0.9-1.1 times, the left (the clock) at 1
PLAY_SHARE, PLAY_SLACK = 0.9, 0.15


class StoreError(Exception):
    """A request the store refuses; ``status`` is the HTTP status that says why."""

    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status


def now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


class Store:
    def __init__(self, path: str | Path, definition: Definition, n_pairs: int = 20, attention: int = 0):
        self.path = Path(path)
        self.definition = definition
        self.n_pairs = n_pairs
        self.attention = attention
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.connect() as db:
            mode = db.execute("PRAGMA journal_mode=WAL").fetchone()[0]
            if mode.lower() != "wal":
                raise OSError(f"{self.path}: SQLite would not use WAL mode (got {mode})")
            cols = [r[1] for r in db.execute("PRAGMA table_info(assignments)")]
            if cols and "played_through_at" not in cols:
                raise ValueError(
                    f"{self.path}: votes of an older version of the test server (schema 1); analyse them with "
                    "that version, and use a new database for this one"
                )
            db.executescript(SCHEMA)
            fingerprint = self._fingerprint()
            row = db.execute("SELECT value FROM meta WHERE key = 'definition'").fetchone()
            if row is None:
                db.execute("INSERT INTO meta VALUES ('definition', ?)", (fingerprint,))
                db.execute("INSERT OR IGNORE INTO meta VALUES ('schema', ?)", (SCHEMA_VERSION,))
                db.execute("INSERT OR IGNORE INTO meta VALUES ('secret', ?)", (secrets.token_hex(32),))
            elif row[0] != fingerprint:
                raise ValueError(
                    f"{self.path}: these votes belong to another test definition (its videos differ from "
                    f"{definition.path}'s); use a new database for a new test"
                )
            self.secret = bytes.fromhex(db.execute("SELECT value FROM meta WHERE key = 'secret'").fetchone()[0])

    def _fingerprint(self) -> str:
        d = self.definition
        h = hashlib.sha256(repr((d.mode, d.systems, d.pairs, d.reference, d.conditions, d.snrs)).encode())
        for s in d.sentences:
            h.update(repr((s.utt, sorted((k, v.sha256) for k, v in s.videos.items()))).encode())
        return h.hexdigest()

    def keyed(self, what: str, value: str, n: int = 16) -> str:
        """A keyed hash (HMAC-SHA256 with this database's secret) of a client's address or browser:
        enough to see many viewers from one client, not enough to recover the address."""
        return hmac.new(self.secret, f"{what}:{value}".encode(), hashlib.sha256).hexdigest()[:n]

    @contextlib.contextmanager
    def connect(self):
        db = sqlite3.connect(self.path, timeout=30, isolation_level=None)
        try:
            db.execute("PRAGMA foreign_keys = ON")
            db.execute("PRAGMA synchronous = FULL")
            db.execute("PRAGMA busy_timeout = 30000")
            yield db
        finally:
            db.close()

    @contextlib.contextmanager
    def transaction(self):
        with self.connect() as db:
            db.execute("BEGIN IMMEDIATE")
            try:
                yield db
            except BaseException:
                db.execute("ROLLBACK")
                raise
            db.execute("COMMIT")

    # viewers
    def new_viewer(self, client: str = "", agent: str = "") -> tuple[int, str]:
        """A new anonymous viewer and their assignments; returns (number, token). ``client`` and
        ``agent`` are stored as keyed hashes."""
        token = secrets.token_urlsafe(24)
        client_id = self.keyed("client", client) if client else ""
        agent_id = self.keyed("agent", agent, 12) if agent else ""
        with self.transaction() as db:
            cur = db.execute(
                "INSERT INTO viewers (token, seed, created_at, client, agent) VALUES (?, 0, ?, ?, ?)",
                (token, now(), client_id, agent_id),
            )
            number = cur.lastrowid
            seed = viewer_seed(self.definition.seed, number)
            db.execute("UPDATE viewers SET seed = ? WHERE id = ?", (seed, number))
            stamp = now()
            for t in assign(self.definition, seed, self.n_pairs, self.attention, number=number):
                s = self.definition.by_utt[t.utt]
                left = s.videos[self._key(t.left, t.snr)]
                right = s.videos[t.right] if t.right is not None else None
                durations = [v.duration for v in (left, right) if v is not None]
                db.execute(
                    "INSERT INTO assignments (viewer_id, position, kind, utt, left_system, right_system, "
                    "left_sha256, right_sha256, snr, duration, assigned_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
                    (
                        number,
                        t.position,
                        t.kind,
                        t.utt,
                        t.left,
                        t.right,
                        left.sha256,
                        right.sha256 if right else None,
                        None if t.snr is None else (t.snr if isinstance(t.snr, str) else format(t.snr, "g")),
                        max(durations) if all(x is not None for x in durations) else None,
                        stamp,
                    ),
                )
        return number, token

    def _key(self, system: str, snr) -> str:
        if self.definition.mode == "intelligibility":
            from vsynth.abtest.definition import stimulus

            return stimulus(system, snr)
        return system

    def viewer(self, token: str | None) -> int:
        """The viewer a token belongs to; a missing one is 401, an unknown (forged) one 403."""
        if not token:
            raise StoreError(401, "no viewer id: start the test from its first page")
        if not isinstance(token, str) or len(token) > 64:
            raise StoreError(403, "unknown viewer id")
        with self.connect() as db:
            row = db.execute("SELECT id FROM viewers WHERE token = ?", (token,)).fetchone()
        if row is None:
            raise StoreError(403, "unknown viewer id")
        return row[0]

    def seed(self, viewer: int) -> int:
        with self.connect() as db:
            return db.execute("SELECT seed FROM viewers WHERE id = ?", (viewer,)).fetchone()[0]

    def assignments(self, viewer: int) -> list[Trial]:
        with self.connect() as db:
            rows = db.execute(
                "SELECT position, utt, left_system, right_system, kind, snr FROM assignments "
                "WHERE viewer_id = ? ORDER BY position",
                (viewer,),
            ).fetchall()
        return [Trial(*r[:5], _snr(r[5])) for r in rows]

    # trials and votes
    @staticmethod
    def _progress(db: sqlite3.Connection, viewer: int) -> tuple[int, int]:
        return db.execute(
            "SELECT COUNT(v.position), COUNT(*) FROM assignments a LEFT JOIN votes v "
            "ON a.viewer_id = v.viewer_id AND a.position = v.position WHERE a.viewer_id = ?",
            (viewer,),
        ).fetchone()

    def progress(self, viewer: int) -> tuple[int, int]:
        """(votes cast, trials assigned) of a viewer."""
        with self.connect() as db:
            return self._progress(db, viewer)

    TRIAL = ["position", "utt", "left_system", "right_system", "left_sha256", "right_sha256", "kind", "snr", "duration"]

    def next_trial(self, viewer: int) -> tuple[dict | None, int, int]:
        """The first trial without a vote (marked shown now, once), the votes cast and the total."""
        with self.transaction() as db:
            done, total = self._progress(db, viewer)
            row = db.execute(
                "SELECT a.position, a.utt, a.left_system, a.right_system, a.left_sha256, a.right_sha256, a.kind, "
                "a.snr, a.duration, a.first_shown_at FROM assignments a LEFT JOIN votes v "
                "ON a.viewer_id = v.viewer_id AND a.position = v.position "
                "WHERE a.viewer_id = ? AND v.position IS NULL ORDER BY a.position LIMIT 1",
                (viewer,),
            ).fetchone()
            if row is None:
                return None, done, total
            if row[9] is None:
                db.execute(
                    "UPDATE assignments SET first_shown_at = ? WHERE viewer_id = ? AND position = ?",
                    (now(), viewer, row[0]),
                )
        return dict(zip(self.TRIAL, row[:9])), done, total

    def _shown(self, db, viewer: int, position: int, columns: str):
        row = db.execute(
            f"SELECT first_shown_at, {columns} FROM assignments WHERE viewer_id = ? AND position = ?",
            (viewer, position),
        ).fetchone()
        if row is None:
            raise StoreError(404, f"trial {position} is not assigned to this viewer")
        if row[0] is None:
            raise StoreError(409, f"trial {position} has not been shown to this viewer yet")
        return row[1:]

    def played(self, viewer: int, position: int, event: str, clock: float | None = None) -> bool:
        """A playback event the page reports: ``start`` (each play) or ``end`` (both videos ended).
        An end counts as a play-through where it comes at least the stimulus's duration (times
        PLAY_SHARE, less PLAY_SLACK) after the last start, on the server's clock; returns whether
        the trial is now played through. An end without a start, or too soon, is a 409."""
        clock = time.time() if clock is None else clock
        with self.transaction() as db:
            voted = db.execute(
                "SELECT 1 FROM votes WHERE viewer_id = ? AND position = ?", (viewer, position)
            ).fetchone()
            started, duration, through = self._shown(db, viewer, position, "play_started, duration, played_through_at")
            if voted:
                raise StoreError(409, f"trial {position} has a vote already")
            if event == "start":
                db.execute(
                    "UPDATE assignments SET play_started = ?, plays = plays + 1 WHERE viewer_id = ? AND position = ?",
                    (clock, viewer, position),
                )
                return through is not None
            if started is None:
                raise StoreError(409, f"trial {position}: an end of playback without a start")
            elapsed = clock - started
            need = (duration or 0.0) * PLAY_SHARE - PLAY_SLACK
            if elapsed < need:
                raise StoreError(
                    409,
                    f"trial {position}: playback ended {elapsed:.2f} s after it started; the stimulus lasts "
                    f"{duration:.2f} s: not played through",
                )
            if through is None:
                db.execute(
                    "UPDATE assignments SET played_through_at = ? WHERE viewer_id = ? AND position = ?",
                    (now(), viewer, position),
                )
        return True

    def vote(
        self,
        viewer: int,
        position: int,
        choice: str,
        plays: int | None = None,
        require_play: bool = False,
        correct: int | None = None,
    ) -> str | None:
        """Store a vote; returns the chosen system (None for no preference). ``choice`` is
        ``left``/``right``/``none`` (A/B), ``1``-``5`` (MOS) or the typed answer (intelligibility,
        with ``correct``, the keywords it got right). With ``require_play`` the trial must have been
        played through (``played``); the plays stored are the server's count of starts."""
        with self.transaction() as db:
            left, right, through, counted = self._shown(
                db, viewer, position, "left_system, right_system, played_through_at, plays"
            )
            if require_play and through is None:
                raise StoreError(409, f"trial {position} has not been played through yet")
            if right is not None:
                if choice not in ("left", "right", "none"):
                    raise StoreError(400, f"choice must be left, right or none, not {choice!r}")
                chosen = {"left": left, "right": right, "none": None}[choice]
            else:
                chosen = left
            try:
                db.execute(
                    "INSERT INTO votes VALUES (?, ?, ?, ?, ?, ?, ?)",
                    (viewer, position, choice, chosen, correct, counted if plays is None else plays, now()),
                )
            except sqlite3.IntegrityError:
                raise StoreError(409, f"trial {position} has a vote already") from None
        return chosen

    def sentence_of(self, viewer: int, position: int) -> str:
        with self.connect() as db:
            row = db.execute(
                "SELECT utt FROM assignments WHERE viewer_id = ? AND position = ?", (viewer, position)
            ).fetchone()
        if row is None:
            raise StoreError(404, f"trial {position} is not assigned to this viewer")
        return row[0]

    # export
    def rows(self) -> list[dict]:
        """Every vote, joined with its assignment (the viewer by number; tokens stay in the database)."""
        with self.connect() as db:
            cur = db.execute(
                "SELECT a.viewer_id, w.client, w.agent, w.created_at, a.position, a.kind, a.utt, a.left_system, "
                "a.right_system, a.left_sha256, a.right_sha256, a.snr, a.duration, v.choice, v.chosen, v.correct, "
                "v.plays, a.first_shown_at, a.played_through_at, v.voted_at "
                "FROM votes v JOIN assignments a ON a.viewer_id = v.viewer_id AND a.position = v.position "
                "JOIN viewers w ON w.id = a.viewer_id ORDER BY a.viewer_id, a.position"
            )
            return [dict(zip(EXPORT_COLUMNS, r)) for r in cur.fetchall()]

    def counts(self) -> dict:
        with self.connect() as db:
            viewers = db.execute("SELECT COUNT(*) FROM viewers").fetchone()[0]
            votes = db.execute("SELECT COUNT(*) FROM votes").fetchone()[0]
            finished = db.execute(
                "SELECT COUNT(*) FROM (SELECT a.viewer_id FROM assignments a LEFT JOIN votes v "
                "ON a.viewer_id = v.viewer_id AND a.position = v.position GROUP BY a.viewer_id "
                "HAVING COUNT(v.position) = COUNT(*))"
            ).fetchone()[0]
        return {"viewers": viewers, "finished": finished, "votes": votes}


def _snr(x):
    if x is None or x == "clean":
        return x
    return float(x)


def to_csv(rows: list[dict]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=EXPORT_COLUMNS, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: ("" if r[k] is None else r[k]) for k in EXPORT_COLUMNS})
    return buf.getvalue()


def read_csv(path: str | Path) -> list[dict]:
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.DictReader(f))
    missing = [c for c in EXPORT_COLUMNS if rows and c not in rows[0]]
    if missing:
        raise ValueError(f"{path}: not a vote export (no column {missing[0]})")
    for r in rows:
        for k in ("chosen", "right_system", "right_sha256", "snr", "played_through_at", "first_shown_at"):
            r[k] = r[k] or None
        r["plays"] = int(r["plays"] or 0)
        r["correct"] = int(r["correct"]) if r["correct"] not in (None, "") else None
        r["duration"] = float(r["duration"]) if r["duration"] not in (None, "") else None
    return rows
