"""The A/B test's votes in SQLite (WAL mode, so the page's readers never wait on a writer, and every
committed vote survives a crash or a restart of the server). Three tables:

- ``viewers``: an anonymous viewer, their secret token (the cookie; never exported) and seed;
- ``assignments``: the pairs a viewer is to see, in the order shown, with both videos' SHA-256
  and when each was first shown;
- ``votes``: at most one per assignment (the primary key), with how often the pair was played and
  its time.

A vote is taken only for a pair assigned to that viewer and already shown to them, once; the
errors carry the HTTP status the server answers with. Each call opens its own connection, so the
store can be shared by the server's threads."""

from __future__ import annotations

import contextlib
import csv
import hashlib
import io
import secrets
import sqlite3
from datetime import datetime, timezone
from pathlib import Path

from vsynth.abtest.assign import Trial, assign, viewer_seed
from vsynth.abtest.definition import Definition

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS viewers (
  id INTEGER PRIMARY KEY AUTOINCREMENT,
  token TEXT NOT NULL UNIQUE,
  seed INTEGER NOT NULL,
  created_at TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS assignments (
  viewer_id INTEGER NOT NULL REFERENCES viewers(id),
  position INTEGER NOT NULL,
  kind TEXT NOT NULL CHECK (kind IN ('test', 'attention')),
  utt TEXT NOT NULL,
  left_system TEXT NOT NULL,
  right_system TEXT NOT NULL,
  left_sha256 TEXT NOT NULL,
  right_sha256 TEXT NOT NULL,
  assigned_at TEXT NOT NULL,
  first_shown_at TEXT,
  PRIMARY KEY (viewer_id, position)
);
CREATE TABLE IF NOT EXISTS votes (
  viewer_id INTEGER NOT NULL,
  position INTEGER NOT NULL,
  choice TEXT NOT NULL CHECK (choice IN ('left', 'right', 'none')),
  chosen TEXT,
  plays INTEGER NOT NULL DEFAULT 0,
  voted_at TEXT NOT NULL,
  PRIMARY KEY (viewer_id, position),
  FOREIGN KEY (viewer_id, position) REFERENCES assignments (viewer_id, position)
);
"""

EXPORT_COLUMNS = [
    "viewer",
    "position",
    "kind",
    "utt",
    "left_system",
    "right_system",
    "left_sha256",
    "right_sha256",
    "choice",
    "chosen",
    "plays",
    "first_shown_at",
    "voted_at",
]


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
            db.executescript(SCHEMA)
            fingerprint = self._fingerprint()
            row = db.execute("SELECT value FROM meta WHERE key = 'definition'").fetchone()
            if row is None:
                db.execute("INSERT INTO meta VALUES ('definition', ?)", (fingerprint,))
            elif row[0] != fingerprint:
                raise ValueError(
                    f"{self.path}: these votes belong to another test definition (its videos differ from "
                    f"{definition.path}'s); use a new database for a new test"
                )

    def _fingerprint(self) -> str:
        d = self.definition
        h = hashlib.sha256(repr((d.systems, d.pairs, d.reference)).encode())
        for s in d.sentences:
            h.update(repr((s.utt, sorted((k, v.sha256) for k, v in s.videos.items()))).encode())
        return h.hexdigest()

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
    def new_viewer(self) -> tuple[int, str]:
        """A new anonymous viewer and their assignments; returns (number, token)."""
        token = secrets.token_urlsafe(24)
        with self.transaction() as db:
            cur = db.execute("INSERT INTO viewers (token, seed, created_at) VALUES (?, 0, ?)", (token, now()))
            number = cur.lastrowid
            seed = viewer_seed(self.definition.seed, number)
            db.execute("UPDATE viewers SET seed = ? WHERE id = ?", (seed, number))
            stamp = now()
            for t in assign(self.definition, seed, self.n_pairs, self.attention):
                s = self.definition.by_utt[t.utt]
                db.execute(
                    "INSERT INTO assignments VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, NULL)",
                    (
                        number,
                        t.position,
                        t.kind,
                        t.utt,
                        t.left,
                        t.right,
                        s.videos[t.left].sha256,
                        s.videos[t.right].sha256,
                        stamp,
                    ),
                )
        return number, token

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
                "SELECT position, utt, left_system, right_system, kind FROM assignments "
                "WHERE viewer_id = ? ORDER BY position",
                (viewer,),
            ).fetchall()
        return [Trial(*r) for r in rows]

    # trials and votes
    @staticmethod
    def _progress(db: sqlite3.Connection, viewer: int) -> tuple[int, int]:
        return db.execute(
            "SELECT COUNT(v.position), COUNT(*) FROM assignments a LEFT JOIN votes v "
            "ON a.viewer_id = v.viewer_id AND a.position = v.position WHERE a.viewer_id = ?",
            (viewer,),
        ).fetchone()

    def progress(self, viewer: int) -> tuple[int, int]:
        """(votes cast, pairs assigned) of a viewer."""
        with self.connect() as db:
            return self._progress(db, viewer)

    def next_trial(self, viewer: int) -> tuple[dict | None, int, int]:
        """The first pair without a vote (marked shown now, once), the votes cast and the total."""
        with self.transaction() as db:
            done, total = self._progress(db, viewer)
            row = db.execute(
                "SELECT a.position, a.utt, a.left_system, a.right_system, a.left_sha256, a.right_sha256, a.kind, "
                "a.first_shown_at FROM assignments a LEFT JOIN votes v "
                "ON a.viewer_id = v.viewer_id AND a.position = v.position "
                "WHERE a.viewer_id = ? AND v.position IS NULL ORDER BY a.position LIMIT 1",
                (viewer,),
            ).fetchone()
            if row is None:
                return None, done, total
            if row[7] is None:
                db.execute(
                    "UPDATE assignments SET first_shown_at = ? WHERE viewer_id = ? AND position = ?",
                    (now(), viewer, row[0]),
                )
        keys = ["position", "utt", "left_system", "right_system", "left_sha256", "right_sha256", "kind"]
        return dict(zip(keys, row[:7])), done, total

    def vote(self, viewer: int, position: int, choice: str, plays: int = 0) -> str | None:
        """Store a vote; returns the chosen system (None for no preference)."""
        if choice not in ("left", "right", "none"):
            raise StoreError(400, f"choice must be left, right or none, not {choice!r}")
        with self.transaction() as db:
            row = db.execute(
                "SELECT left_system, right_system, first_shown_at FROM assignments "
                "WHERE viewer_id = ? AND position = ?",
                (viewer, position),
            ).fetchone()
            if row is None:
                raise StoreError(404, f"pair {position} is not assigned to this viewer")
            if row[2] is None:
                raise StoreError(409, f"pair {position} has not been shown to this viewer yet")
            chosen = {"left": row[0], "right": row[1], "none": None}[choice]
            try:
                db.execute(
                    "INSERT INTO votes VALUES (?, ?, ?, ?, ?, ?)", (viewer, position, choice, chosen, plays, now())
                )
            except sqlite3.IntegrityError:
                raise StoreError(409, f"pair {position} has a vote already") from None
        return chosen

    # export
    def rows(self) -> list[dict]:
        """Every vote, joined with its assignment (the viewer by number; tokens stay in the database)."""
        with self.connect() as db:
            cur = db.execute(
                "SELECT a.viewer_id, a.position, a.kind, a.utt, a.left_system, a.right_system, a.left_sha256, "
                "a.right_sha256, v.choice, v.chosen, v.plays, a.first_shown_at, v.voted_at "
                "FROM votes v JOIN assignments a ON a.viewer_id = v.viewer_id AND a.position = v.position "
                "ORDER BY a.viewer_id, a.position"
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
        r["chosen"] = r["chosen"] or None
        r["plays"] = int(r["plays"] or 0)
    return rows
