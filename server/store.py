"""SQLite persistence: sessions, their event records in order, jobs; blobs as files named by content hash.

The data folder also holds ``tmp/`` (every temporary folder the server makes: extracted uploads, simulated
tours) and ``jobs/<id>/`` (a community job's result files). :meth:`Store.sweep` at start removes what a killed
process left (``tmp/``, partial ``blobs/.upload-*``, records of an unfinished import) and :meth:`Store.collect`
removes blobs and job folders nothing live names (docs/service.md, "The data folder and what is collected").

Every accepted record is committed before the request that sent it is acknowledged (WAL;
``synchronous=NORMAL`` survives a killed process, ``FULL`` also a power cut), so a session is
rebuilt exactly after a crash by replaying its records.
One connection guarded by a lock: SQLite serialises writers anyway, and the calls are short.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sqlite3
import tempfile
import threading
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mapping.events import AnyEvent

_SCHEMA = """
CREATE TABLE IF NOT EXISTS sessions (
    id TEXT PRIMARY KEY, name TEXT NOT NULL, created REAL NOT NULL,
    particles INTEGER NOT NULL, seed INTEGER NOT NULL, language INTEGER NOT NULL,
    profile TEXT NOT NULL DEFAULT 'paper', odometry_delay_s REAL
);
CREATE TABLE IF NOT EXISTS records (
    session TEXT NOT NULL, seq INTEGER NOT NULL, kind TEXT NOT NULL, body TEXT NOT NULL,
    PRIMARY KEY (session, seq)
) WITHOUT ROWID;
CREATE TABLE IF NOT EXISTS jobs (
    id TEXT PRIMARY KEY, kind TEXT NOT NULL, session TEXT, state TEXT NOT NULL,
    progress REAL NOT NULL, error TEXT, blob TEXT, params TEXT NOT NULL,
    offset INTEGER NOT NULL DEFAULT 0, result TEXT, created REAL NOT NULL
);
"""

#: Record kinds: a tour-log event, or the end of a log (the mapper closes its current region).
EVENT, FINISH = "event", "finish"
#: Job states whose row still needs its blob and folder whatever else (done jobs keep theirs too, see collect).
_LIVE_JOB_STATES = ("queued", "running")


@dataclass(frozen=True)
class SessionRow:
    id: str
    name: str
    created: float
    particles: int
    seed: int
    language: bool
    profile: str = "paper"  # mapping.config_profiles; a database older than profiles reads "paper"
    #: the laser-odometry delay (s) a log job estimated from the session's first upload when its profile has
    #: ``nodes.odometry_delay_auto`` (server/log_replay.py); None when none was (a database older than it reads None)
    odometry_delay_s: float | None = None


@dataclass(frozen=True)
class JobRow:
    id: str
    kind: str
    session: str | None
    state: str
    progress: float
    error: str | None
    blob: str | None
    params: dict[str, Any]
    offset: int
    result: Any
    created: float


def canonical(record: dict[str, Any]) -> str:
    """The stored text of a record: compact JSON, floats in shortest round-trip form."""
    return json.dumps(record, separators=(",", ":"), allow_nan=False)


@dataclass(frozen=True)
class Record:
    """A record on its way to the store and the mapper: its kind, its stored text and, for an event decoded at the
    edge (a route, the log job), the typed event, so nothing downstream decodes the text again."""

    kind: str
    body: str
    event: AnyEvent | None = None

    @classmethod
    def of(cls, event: AnyEvent) -> Record:
        """An event record; its stored text decodes back to ``event`` (:meth:`ScanEvent.to_record` round-trips)."""
        return cls(EVENT, canonical(event.to_record()), event)


#: The end of a log (the mapper closes its current region).
FINISH_RECORD = Record(FINISH, "{}")


def _session_row(r: Sequence[Any]) -> SessionRow:
    return SessionRow(r[0], r[1], r[2], r[3], r[4], bool(r[5]), r[6], None if r[7] is None else float(r[7]))


class Store:
    """The database file plus the blob folder."""

    def __init__(
        self, db_path: Path, blob_dir: Path, *, synchronous: str = "NORMAL", blob_grace_seconds: float = 3600.0
    ) -> None:
        # Owner-only (0700 folders, 0600 files): the records and uploads are the user's data. SQLite gives its
        # -wal/-shm files the database file's mode; an older, wider database is narrowed here.
        db_path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
        blob_dir.mkdir(mode=0o700, parents=True, exist_ok=True)
        os.close(os.open(db_path, os.O_WRONLY | os.O_CREAT, 0o600))
        for path in (db_path, db_path.with_name(db_path.name + "-wal"), db_path.with_name(db_path.name + "-shm")):
            if path.exists():
                path.chmod(0o600)
        blob_dir.chmod(0o700)
        self.blob_dir = blob_dir
        self.tmp_dir = blob_dir.parent / "tmp"
        self.jobs_dir = blob_dir.parent / "jobs"
        self.tmp_dir.mkdir(mode=0o700, exist_ok=True)
        self.blob_grace_seconds = blob_grace_seconds
        #: blobs this process stored that no record or job names yet (name -> monotonic time stored): an image
        #: posted before the event naming it is kept ``blob_grace_seconds`` for that event.
        self._pinned: dict[str, float] = {}
        self._lock = threading.Lock()
        self._collect_lock = threading.Lock()
        self._db = sqlite3.connect(db_path, check_same_thread=False, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        # WAL + NORMAL: a committed transaction survives the process being killed (not a power cut).
        self._db.execute(f"PRAGMA synchronous={'FULL' if synchronous == 'FULL' else 'NORMAL'}")
        self._db.executescript(_SCHEMA)
        columns = {r[1] for r in self._db.execute("PRAGMA table_info(sessions)")}
        if "profile" not in columns:  # a database made before sessions had a config profile: theirs is "paper"
            self._db.execute("ALTER TABLE sessions ADD COLUMN profile TEXT NOT NULL DEFAULT 'paper'")
        if "odometry_delay_s" not in columns:  # a database made before log jobs estimated the delay: none was
            self._db.execute("ALTER TABLE sessions ADD COLUMN odometry_delay_s REAL")

    def close(self) -> None:
        with self._lock:
            self._db.close()

    # -- sessions ---------------------------------------------------------------------------
    def add_session(self, row: SessionRow) -> None:
        with self._lock:
            self._db.execute(
                "INSERT INTO sessions VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                (row.id, row.name, row.created, row.particles, row.seed, int(row.language), row.profile,
                 row.odometry_delay_s),
            )

    def set_odometry_delay(self, session_id: str, delay_s: float) -> None:
        """Store the laser-odometry delay a session maps with (:attr:`SessionRow.odometry_delay_s`)."""
        with self._lock:
            self._db.execute("UPDATE sessions SET odometry_delay_s = ? WHERE id = ?", (float(delay_s), session_id))

    def sessions(self) -> list[SessionRow]:
        with self._lock:
            rows = self._db.execute("SELECT * FROM sessions ORDER BY created, id").fetchall()
        return [_session_row(r) for r in rows]

    def session(self, session_id: str) -> SessionRow | None:
        with self._lock:
            r = self._db.execute("SELECT * FROM sessions WHERE id = ?", (session_id,)).fetchone()
        return None if r is None else _session_row(r)

    def delete_session(self, session_id: str) -> None:
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            self._db.execute("DELETE FROM records WHERE session = ?", (session_id,))
            self._db.execute("DELETE FROM sessions WHERE id = ?", (session_id,))
            self._db.execute("COMMIT")
        self.collect()

    def discard_records(self, session_id: str) -> None:
        """Delete the records stored under ``session_id`` (an import's staged records after a failure)."""
        with self._lock:
            self._db.execute("DELETE FROM records WHERE session = ?", (session_id,))

    def adopt_records(self, staging: str, session_id: str) -> None:
        """Move the records staged under ``staging`` (no session row) to ``session_id``, in one statement."""
        with self._lock:
            self._db.execute("UPDATE records SET session = ? WHERE session = ?", (session_id, staging))

    # -- records ----------------------------------------------------------------------------
    def next_seq(self, session_id: str) -> int:
        with self._lock:
            (n,) = self._db.execute("SELECT COUNT(*) FROM records WHERE session = ?", (session_id,)).fetchone()
        return int(n)

    def append(
        self, session_id: str, first_seq: int, records: Sequence[tuple[str, str]], *, job: tuple[str, int] | None = None
    ) -> None:
        """Insert ``(kind, body)`` records at ``first_seq..`` in one transaction (and a job's log offset with them)."""
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                self._db.executemany(
                    "INSERT INTO records VALUES (?, ?, ?, ?)",
                    [(session_id, first_seq + i, kind, body) for i, (kind, body) in enumerate(records)],
                )
                if job is not None:
                    self._db.execute("UPDATE jobs SET offset = ? WHERE id = ?", (job[1], job[0]))
                self._db.execute("COMMIT")
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
        if self._pinned:
            for kind, body in records:
                if kind == EVENT and '"file":' in body:
                    self._pinned.pop(str(json.loads(body).get("file")), None)

    def records(self, session_id: str, start: int = 0, stop: int | None = None) -> list[tuple[int, str, str]]:
        """``(seq, kind, body)`` in order, ``start <= seq < stop``."""
        with self._lock:
            rows = self._db.execute(
                "SELECT seq, kind, body FROM records WHERE session = ? AND seq >= ? AND seq < ? ORDER BY seq",
                (session_id, start, stop if stop is not None else 2**62),
            ).fetchall()
        return [(int(s), k, b) for s, k, b in rows]

    def iter_records(self, session_id: str, *, chunk: int = 2000) -> Iterator[tuple[int, str, str]]:
        start = 0
        while True:
            rows = self.records(session_id, start, start + chunk)
            yield from rows
            if len(rows) < chunk:
                return
            start += chunk

    def last_event_body(self, session_id: str) -> str | None:
        with self._lock:
            r = self._db.execute(
                "SELECT body FROM records WHERE session = ? AND kind = ? ORDER BY seq DESC LIMIT 1",
                (session_id, EVENT),
            ).fetchone()
        return None if r is None else str(r[0])

    # -- jobs -------------------------------------------------------------------------------
    def add_job(self, job_id: str, kind: str, session: str | None, blob: str | None, params: dict[str, Any]) -> None:
        with self._lock:
            self._db.execute(
                "INSERT INTO jobs (id, kind, session, state, progress, blob, params, created) "
                "VALUES (?, ?, ?, 'queued', 0, ?, ?, ?)",
                (job_id, kind, session, blob, json.dumps(params), time.time()),
            )
        if blob is not None:
            self._pinned.pop(blob, None)

    def update_job(self, job_id: str, **fields: Any) -> None:
        if "result" in fields:
            fields["result"] = json.dumps(fields["result"])
        cols = ", ".join(f"{k} = ?" for k in fields)
        with self._lock:
            self._db.execute(f"UPDATE jobs SET {cols} WHERE id = ?", (*fields.values(), job_id))

    def job(self, job_id: str) -> JobRow | None:
        with self._lock:
            r = self._db.execute("SELECT * FROM jobs WHERE id = ?", (job_id,)).fetchone()
        return None if r is None else _job_row(r)

    def jobs(self, *, states: Sequence[str] | None = None) -> list[JobRow]:
        with self._lock:
            rows = self._db.execute("SELECT * FROM jobs ORDER BY created, id").fetchall()
        out = [_job_row(r) for r in rows]
        return [j for j in out if states is None or j.state in states]

    # -- blobs ------------------------------------------------------------------------------
    def put_blob(self, source: Any, *, suffix: str, limit: int) -> tuple[str, int]:
        """Copy a binary file object into ``blobs/<sha256><suffix>``; returns (name, size).

        Raises :class:`ValueError` when it holds more than ``limit`` bytes (nothing is kept)."""
        h = hashlib.sha256()
        size = 0
        fd, tmp = tempfile.mkstemp(dir=self.blob_dir, prefix=".upload-")
        try:
            with os.fdopen(fd, "wb") as out:
                while block := source.read(1 << 20):
                    size += len(block)
                    if size > limit:
                        raise ValueError(f"larger than the upload limit of {limit} bytes")
                    h.update(block)
                    out.write(block)
            name = h.hexdigest() + suffix
            self._pinned[name] = time.monotonic()
            os.replace(tmp, self.blob_dir / name)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        return name, size

    def blob_path(self, name: str) -> Path:
        """The file of a blob name this store issued; :class:`KeyError` for anything else (no path escapes)."""
        stem = name.split(".", 1)[0]
        if len(stem) != 64 or any(c not in "0123456789abcdef" for c in stem) or "/" in name or "\\" in name:
            raise KeyError(name)
        p = self.blob_dir / name
        if not p.is_file():
            raise KeyError(name)
        return p


    # -- collection -------------------------------------------------------------------------
    def sweep(self) -> None:
        """At start, before serving: remove what a killed process left behind (nothing is in flight yet) —
        ``tmp/`` (extracted uploads), partial uploads ``blobs/.upload-*``, the records of an import that never
        got its session (staged under an id with no row) — then :meth:`collect`."""
        shutil.rmtree(self.tmp_dir, ignore_errors=True)
        self.tmp_dir.mkdir(mode=0o700, exist_ok=True)
        for partial in self.blob_dir.glob(".upload-*"):
            partial.unlink(missing_ok=True)
        with self._lock:
            self._db.execute("DELETE FROM records WHERE session NOT IN (SELECT id FROM sessions)")
        self.collect()

    def referenced_blobs(self) -> set[str]:
        """Blob names something live needs: image events of stored records (a session's, or an import's being staged:
        a deleted session's records are deleted with it), jobs queued or running, and done jobs
        but those of a deleted session (a done log job's blob is its session's provenance input, a done community
        job's the upload its result came from)."""
        with self._lock:
            files = self._db.execute(
                "SELECT DISTINCT json_extract(body, '$.file') FROM records "
                "WHERE kind = ? AND body LIKE '%\"file\":%'",
                (EVENT,),
            ).fetchall()
            jobs = self._db.execute(
                "SELECT blob FROM jobs WHERE blob IS NOT NULL AND (state IN (?, ?) OR (state = 'done' AND "
                "(session IS NULL OR session IN (SELECT id FROM sessions))))",
                _LIVE_JOB_STATES,
            ).fetchall()
        return {str(f) for (f,) in files if f} | {str(b) for (b,) in jobs}

    def collect(self) -> list[str]:
        """Remove blobs nothing live names (:meth:`referenced_blobs`; a blob this process stored within
        ``blob_grace_seconds`` and nothing names yet is kept) and the result folders of community jobs that are
        gone, failed or cancelled; returns the removed names. Runs at start, after a job ends and after a
        session is deleted."""
        removed: list[str] = []
        with self._collect_lock:
            now = time.monotonic()
            for name, stored in list(self._pinned.items()):
                if now - stored >= self.blob_grace_seconds:
                    self._pinned.pop(name, None)
            keep = self.referenced_blobs() | set(self._pinned)
            for path in self.blob_dir.iterdir():
                if path.name.startswith(".") or path.name in keep or not path.is_file():
                    continue
                path.unlink(missing_ok=True)
                removed.append(path.name)
            if self.jobs_dir.is_dir():
                with self._lock:
                    alive = {r[0] for r in self._db.execute("SELECT id FROM jobs WHERE state IN (?, ?, 'done')",
                                                            _LIVE_JOB_STATES)}  # fmt: skip
                for folder in self.jobs_dir.iterdir():
                    if folder.name not in alive:
                        shutil.rmtree(folder, ignore_errors=True)
                        removed.append(f"jobs/{folder.name}")
        return removed


def _job_row(r: tuple[Any, ...]) -> JobRow:
    return JobRow(
        id=r[0], kind=r[1], session=r[2], state=r[3], progress=float(r[4]), error=r[5], blob=r[6],
        params=json.loads(r[7]), offset=int(r[8]), result=None if r[9] is None else json.loads(r[9]), created=r[10],
    )
