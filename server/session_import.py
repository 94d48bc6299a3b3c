"""``POST /api/sessions/import``: a session export validated while it streams, stored staged, adopted at the end.

The upload is read one line at a time (lines capped as every reader's, :data:`mapping.io.limits.MAX_LINE_BYTES`);
each line is checked (JSON, event schema and caps, uploaded image, time order, withdraw rule) before the next is
read, so the first bad line fails the import at once, naming it as ``file: NAME:LINE: field: reason``. Valid
records go to the store in chunks under a staging id that has no session row: no route sees them (every route
starts from the row), so a failed import deletes them and leaves nothing, and a server killed mid-import leaves
only row-less records, which the next start sweeps (:meth:`server.store.Store.sweep`). At the end the session is
created as ``POST /api/sessions`` creates one (its cap included) and the records move under its id in one
statement. Memory stays one chunk of record texts whatever the file's size.
"""

from __future__ import annotations

import json
import secrets
from collections.abc import Callable, Iterator
from typing import IO

from fastapi import HTTPException
from pydantic import ValidationError

from mapping.errors import InputError
from mapping.events import CorrectionLog, ImageEvent, Withdrawals, event_from_record
from mapping.io.limits import bounded_lines
from server.errors import validation_message
from server.models import SessionCreate
from server.store import EVENT, FINISH, Store, canonical

#: The first line's ``type`` of a session export.
EXPORT_HEADER = "semmap.session"
#: The largest ``odometry_delay_s`` an export header may carry (s; the estimator's grid ends at 0.25).
MAX_DELAY_S = 10.0
#: Record texts stored per transaction while an import streams.
CHUNK = 1000


class ImportRefused(HTTPException):
    """The import's one error: 422 naming the file, its line and the field."""

    def __init__(self, name: str, line: int, where: str) -> None:
        super().__init__(422, f"file: {name}:{line}: {where}")


def _lines(fh: IO[bytes], name: str) -> Iterator[tuple[int, str]]:
    """``(line number, text)`` of each non-blank line, read one at a time (a too long line is refused unread)."""
    try:
        for lineno, raw in bounded_lines(fh, where=name):
            text = raw.decode("utf-8", errors="replace")
            if text.strip():
                yield lineno, text
    except InputError as err:
        raise ImportRefused(name, err.line, err.reason) from None


def _header(lineno: int, text: str, name: str) -> tuple[SessionCreate, float | None]:
    try:
        header = json.loads(text)
    except json.JSONDecodeError:
        header = None
    if not isinstance(header, dict) or header.get("type") != EXPORT_HEADER:
        raise ImportRefused(name, lineno, f"not a semmap session export (first line type {EXPORT_HEADER!r})")
    try:
        # The same bounds as POST /api/sessions (a seed SQLite cannot store used to be a 500).
        body = SessionCreate.model_validate({k: header[k] for k in ("name", "particles", "seed", "language", "profile")
                                             if k in header})
    except ValidationError as exc:
        raise ImportRefused(name, lineno, validation_message(exc)) from None
    delay = header.get("odometry_delay_s")  # the delay the exported session mapped with (server/log_replay.py)
    if delay is not None and (isinstance(delay, bool) or not isinstance(delay, (int, float))
                              or not 0.0 <= delay <= MAX_DELAY_S):
        raise ImportRefused(name, lineno, f"odometry_delay_s: not a delay in seconds from 0 to {MAX_DELAY_S:g} "
                                          f"({delay!r})")
    return body, None if delay is None else float(delay)


class _Checker:
    """The stream rules of a session's records, applied one record at a time (what the event routes check per
    batch): schema, uploaded image, time order, the withdraw rules (of utterances and of corrections)."""

    def __init__(self, store: Store, name: str) -> None:
        self.store, self.name = store, name
        self.last_t = float("-inf")
        self.withdrawals = Withdrawals()
        self.corrections = CorrectionLog()

    def record(self, lineno: int, text: str) -> tuple[str, str]:
        """The stored ``(kind, body)`` of one line, or :class:`ImportRefused` naming it."""
        try:
            rec = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ImportRefused(self.name, lineno, f"not valid JSON ({exc.msg})") from None
        if isinstance(rec, dict) and rec.get("type") == "semmap.finish":
            return FINISH, "{}"
        try:
            event = event_from_record(rec, file=self.name, line=lineno)
        except InputError as err:
            raise ImportRefused(self.name, lineno, f"{err.field + ': ' if err.field else ''}{err.reason}") from None
        if event is None:
            raise ImportRefused(self.name, lineno, f"type: unknown event type {rec.get('type')!r}")
        if isinstance(event, ImageEvent):
            try:
                self.store.blob_path(event.file)
            except KeyError:
                raise ImportRefused(self.name, lineno, f"file: no uploaded image {event.file!r} (POST .../images first)") from None
        if event.t < self.last_t:
            raise ImportRefused(self.name, lineno, f"t: time goes backwards ({event.t!r} < {self.last_t!r}, the line before)")
        self.last_t = event.t
        bad = self.withdrawals.check(event)
        if bad is not None:
            raise ImportRefused(self.name, lineno, f"utterance: {bad}")
        bad = self.corrections.check(event)
        if bad is not None:
            raise ImportRefused(self.name, lineno, f"correction: {bad}")
        return EVENT, canonical(event.to_record())


def import_session(fh: IO[bytes], name: str, store: Store, *, create: Callable[[SessionCreate], str]) -> str:
    """Validate and store the export in ``fh``; ``create`` makes the session (as ``POST /api/sessions``: it may
    refuse); returns its id."""
    lines = _lines(fh, name)
    first = next(lines, None)
    if first is None:
        raise ImportRefused(name, 1, f"not a semmap session export (first line type {EXPORT_HEADER!r})")
    body, delay = _header(*first, name)
    staging = "import-" + secrets.token_hex(6)
    checker = _Checker(store, name)
    chunk: list[tuple[str, str]] = []
    seq = 0
    try:
        for lineno, text in lines:
            chunk.append(checker.record(lineno, text))
            if len(chunk) == CHUNK:
                store.append(staging, seq, chunk)
                seq, chunk = seq + len(chunk), []
        if chunk:
            store.append(staging, seq, chunk)
        session_id = create(body)
        if delay is not None:  # before the records are adopted: the session's first use maps with it
            store.set_odometry_delay(session_id, delay)
        # Not loaded yet (a session loads at its first use), so it finds the records there when it is.
        store.adopt_records(staging, session_id)
    finally:
        store.discard_records(staging)  # nothing after a success; the staged records after a failure
    return session_id
