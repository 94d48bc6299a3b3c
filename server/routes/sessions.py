"""``/api/sessions``: create, list, delete, and everything a session ingests (events, images, utterances, logs).

Handlers that wait for the mapper are ``async`` and wait on the event loop (:meth:`LiveSession.read`), so a
session far behind holds no request thread; the wait is bounded by ``Settings.read_wait_seconds`` (then 503).
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable
from typing import Annotated, Any

from fastapi import APIRouter, File, Form, HTTPException, Response, UploadFile
from fastapi.responses import JSONResponse

from mapping.errors import InputError
from mapping.events import (
    AnyEvent, CorrectionLog, ImageEvent, UtteranceEvent, WithdrawEvent, Withdrawals, event_from_record,
)  # fmt: skip
from mapping.io.tour_log import decode_image
from server.deps import Authorized, JobsDep, LiveSessionDep, RegistryDep, SettingsDep, SignerDep, StoreDep
from server.live_session import LiveSession, MapperBehind, SessionStopped
from server.log_replay import LOG_SUFFIXES, log_suffix
from server.models import (
    EventBatch, EventsAccepted, FileStored, JobCreated, SessionCreate, SessionOut, UtteranceIn, UtteranceOut,
    UtteranceRecord, WithdrawOut,
)  # fmt: skip
from server.narration_view import parse_reason, region_snapshot, utterance_groundings, utterance_parse
from server.registry import SessionLimitError, SessionRegistry
from server.settings import Settings
from server.store import FINISH, FINISH_RECORD, Record, Store
from server.replies import change_sentence, moved_regions, region_changes, rejection_message
from server.views import current_region

router = APIRouter(prefix="/api/sessions", tags=["sessions"], dependencies=[Authorized])


def session_out(registry: SessionRegistry, session_id: str) -> SessionOut:
    row = registry.store.session(session_id)
    if row is None:
        raise HTTPException(404, f"session_id: no session {session_id!r}")
    live = registry.loaded(session_id)
    if live is None:  # not in memory (never used since the start, or unloaded when idle)
        n = registry.store.next_seq(session_id)
        return SessionOut(**row.__dict__, state="stored" if n else "empty", events=n, applied=0, nodes=0, regions=0)
    if live.error:
        state = "error"
    elif live.finished:
        state = "finished"
    elif live.next_seq == 0:
        state = "empty"
    else:
        state = "ready" if live.applied >= live.next_seq else "mapping"
    return SessionOut(
        **row.__dict__, state=state, events=live.next_seq, applied=live.applied,
        nodes=live.node_count, regions=live.region_count, error=live.error,
    )  # fmt: skip


async def read_fresh(
    live: LiveSession, settings: Settings, fn: Callable[..., Any], *args: Any, encode: bool = False, share: str | None = None
) -> Any:
    """``fn(snapshot, *args)`` on the mapper's snapshot after every record acknowledged so far is applied
    (read-your-writes, :meth:`LiveSession.read`); 503 with Retry-After when the mapper has not caught up within
    ``read_wait_seconds``."""
    try:
        return await live.read(fn, *args, timeout=settings.read_wait_seconds, encode=encode, share=share)
    except MapperBehind as exc:
        raise HTTPException(503, str(exc), headers={"Retry-After": str(exc.retry_after)}) from None
    except SessionStopped as exc:
        raise HTTPException(404, str(exc)) from None


async def wait_applied(live: LiveSession, settings: Settings) -> None:
    """Wait (on the event loop) until every acknowledged record is applied; 503 as :func:`read_fresh`."""
    try:
        caught_up = await live.applied_by(timeout=settings.read_wait_seconds)
    except SessionStopped as exc:
        raise HTTPException(404, str(exc)) from None
    if not caught_up:
        exc = MapperBehind(live, settings.read_wait_seconds)
        raise HTTPException(503, str(exc), headers={"Retry-After": str(exc.retry_after)})


def create_or_refuse(registry: SessionRegistry, body: SessionCreate) -> str:
    """A new session's id; 409 past ``Settings.max_sessions``."""
    try:
        row = registry.create(name=body.name, particles=body.particles, seed=body.seed, language=body.language,
                              profile=body.profile)
    except SessionLimitError as exc:
        raise HTTPException(409, str(exc)) from None
    return row.id


@router.post("", status_code=201, response_model=SessionOut, responses={409: {"description": "session limit"}})
def create_session(body: SessionCreate, registry: RegistryDep) -> SessionOut:
    """A new session; its mapper process starts when it first maps or is read."""
    return session_out(registry, create_or_refuse(registry, body))


@router.get("", response_model=list[SessionOut])
def list_sessions(registry: RegistryDep) -> list[SessionOut]:
    return [session_out(registry, row.id) for row in registry.rows()]


@router.get("/{session_id}", response_model=SessionOut)
async def get_session(live: LiveSessionDep, registry: RegistryDep) -> SessionOut:
    """One session's state; it is loaded (a page polling it keeps it loaded; the list does not load any)."""
    return session_out(registry, live.row.id)


@router.delete("/{session_id}", status_code=204)
def delete_session(session_id: str, registry: RegistryDep) -> Response:
    if not registry.delete(session_id):
        raise HTTPException(404, f"session_id: no session {session_id!r}")
    return Response(status_code=204)


def validate_records(records: list[dict[str, Any]], store: Store, *, prefix: str = "events") -> list[Record]:
    """Each record decoded once, as its typed event and stored text; 422 naming ``events[i].field`` for the first
    bad one."""
    out = []
    for i, rec in enumerate(records):
        try:
            event = event_from_record(rec, file=prefix, line=i)
        except InputError as err:
            where = f"{prefix}[{i}]" + (f".{err.field}" if err.field else "")
            raise HTTPException(422, f"{where}: {err.reason}") from None
        if event is None:
            raise HTTPException(422, f"{prefix}[{i}].type: unknown event type {rec.get('type')!r}")
        if isinstance(event, ImageEvent):
            try:
                store.blob_path(event.file)
            except KeyError:
                raise HTTPException(
                    422, f"{prefix}[{i}].file: no uploaded image {event.file!r} (POST .../images first)"
                ) from None
        out.append(Record.of(event))
    return out


def check_time_order(records: list[Record], last_t: float, *, prefix: str = "events", offset: int = 0) -> None:
    for i, record in enumerate(records):
        t = record.event.t if record.event is not None else last_t
        if t < last_t:
            raise HTTPException(
                422, f"{prefix}[{i + offset}].t: time goes backwards ({t!r} < {last_t!r}, the session's latest)"
            )
        last_t = t


@router.post("/{session_id}/events", response_model=EventsAccepted, responses={409: {"description": "seq gap"}})
async def post_events(body: EventBatch, live: LiveSessionDep, store: StoreDep, settings: SettingsDep) -> Any:
    """Append a batch whole or not at all; a batch already applied is acknowledged again, a gap is 409."""
    if len(body.events) > settings.max_batch_events:
        raise HTTPException(422, f"events: {len(body.events)} events, more than {settings.max_batch_events} per batch")
    records = validate_records(body.events, store)
    with live.append_lock:
        expected = live.next_seq
        if body.seq > expected:
            return JSONResponse(
                {"detail": f"seq: {body.seq} would leave a gap; expected {expected}", "next_seq": expected}, 409
            )
        overlap = min(expected - body.seq, len(records))
        if overlap:
            stored = [b for _, _, b in store.records(live.row.id, body.seq, body.seq + overlap)]
            if stored != [r.body for r in records[:overlap]]:
                return JSONResponse(
                    {"detail": f"seq: events {body.seq}..{body.seq + overlap - 1} differ from the ones stored there",
                     "next_seq": expected}, 409,
                )  # fmt: skip
        fresh = records[overlap:]
        check_time_order(fresh, live.last_t, offset=overlap)
        check_withdrawals(fresh, live.withdrawals, offset=overlap)
        check_correction_withdrawals(fresh, live.corrections, offset=overlap)
        if fresh:
            live.append(fresh)
        return EventsAccepted(accepted=len(records), next_seq=live.next_seq, duplicate=not fresh and bool(records))


def check_withdrawals(records: list[Record], state: Withdrawals, *, prefix: str = "events", offset: int = 0) -> None:
    """422 naming ``events[i].utterance`` for a withdraw of an utterance the session (with this batch) does not
    hold, or holds withdrawn already; ``state`` is not changed (storing the records updates it)."""
    bad = state.first_error(r.event for r in records)
    if bad is not None:
        raise HTTPException(422, f"{prefix}[{bad[0] + offset}].utterance: {bad[1]}")


def check_correction_withdrawals(records: list[Record], state: CorrectionLog, *, offset: int = 0) -> None:
    """422 naming ``events[i].correction`` for an undo of a correction the session (with this batch) does not hold
    or undid already; ``state`` is not changed."""
    bad = state.first_error(r.event for r in records)
    if bad is not None:
        raise HTTPException(422, f"events[{bad[0] + offset}].correction: {bad[1]}")


_IMAGE_MAGIC = {b"\x89PNG\r\n\x1a\n": ".png", b"\xff\xd8\xff": ".jpg"}


@router.post("/{session_id}/images", status_code=201, response_model=FileStored)
def post_image(live: LiveSessionDep, store: StoreDep, settings: SettingsDep, file: Annotated[UploadFile, File()]) -> FileStored:
    head = file.file.read(8)
    file.file.seek(0)
    if not head:
        raise HTTPException(422, f"file: {file.filename!r} is empty (zero bytes)")
    suffix = next((s for magic, s in _IMAGE_MAGIC.items() if head.startswith(magic)), None)
    if suffix is None:
        raise HTTPException(422, f"file: {file.filename!r} is neither a PNG nor a JPEG")
    try:
        name, _ = store.put_blob(file.file, suffix=suffix, limit=settings.max_upload_bytes)
    except ValueError as exc:
        raise HTTPException(413, f"file: {exc}") from None
    try:  # every pixel: a frame the camera classifier could not read is refused here, not skipped later
        decode_image(store.blob_path(name), where="file", line=0, name=repr(file.filename))
    except InputError as err:
        raise HTTPException(422, f"file: {err.reason}") from None
    return FileStored(file=name)


async def post_utterance_record(live: LiveSession, settings: Settings, text: str, t: float | None) -> UtteranceOut:
    """Store the utterance like any event, wait until it is applied, and say what it changed.

    The "before" state is read outside ``append_lock`` (the async event route takes that lock on the
    event loop, so it is only ever held for a store append); a record posted in between by another
    client counts as the utterance's change. "No, this is the lab" and "this is not the kitchen" are corrections
    of the robot's region instead (server.routes.corrections.chat_correction)."""
    if live.row.language:
        from server.routes.corrections import chat_correction  # that module builds on this one's reads

        corrected = await chat_correction(live, settings, text)
        if corrected is not None:
            return corrected
    before = await read_fresh(live, settings, region_snapshot)
    with live.append_lock:
        last = live.last_t if math.isfinite(live.last_t) else 0.0
        t = last if t is None else t
        if t < last:
            raise HTTPException(422, f"t: {t!r} is before the session's latest event ({last!r})")
        index = live.withdrawals.utterances
        seq = live.append([Record.of(UtteranceEvent(t=t, text=text))])
    after = await read_fresh(live, settings, region_snapshot)
    if live.row.language:  # the mapper's parse, made once when it applied the utterance
        parse = await read_fresh(live, settings, utterance_parse, index)
        reason = parse_reason(parse)
    else:
        parse, reason = None, "language: off for this session"
    region = await read_fresh(live, settings, current_region)
    understood = parse is not None and reason is None
    changes = region_changes(before, after) if before else []
    if understood:
        message = change_sentence(changes) if before else "Noted; it is grounded once the first node is mapped."
    else:
        message = rejection_message(reason, text, language=live.row.language)
    return UtteranceOut(
        seq=seq, t=t, parse=parse, understood=understood, reason=reason,
        regions_changed=moved_regions(before, after) if before else [], region=region, utterance=index,
        changes=changes, message=message,
    )  # fmt: skip


@router.post("/{session_id}/utterances", response_model=UtteranceOut)
async def post_utterance(body: UtteranceIn, live: LiveSessionDep, settings: SettingsDep) -> UtteranceOut:
    return await post_utterance_record(live, settings, body.text, body.t)


def append_undo(
    live: LiveSession, rule: Withdrawals | CorrectionLog, index: int, noun: str, undo: Callable[[float], AnyEvent]
) -> tuple[int, float]:
    """Store ``undo(t)``, the undo of ``noun`` ``index`` under ``rule``, at the session's latest time; (seq, t).
    404 naming ``index`` for an unknown one, 409 for one undone already. Caller holds ``live.append_lock``."""
    state = rule.status(index)
    if state == "unknown":
        raise HTTPException(404, f"index: no {noun} {index} in this session ({rule.heard()}, counted from 0)")
    if state == "withdrawn":
        raise HTTPException(409, f"index: {noun} {index} is already withdrawn")
    t = live.last_t if math.isfinite(live.last_t) else 0.0
    return live.append([Record.of(undo(t))]), t


@router.delete("/{session_id}/utterances/{index}", response_model=WithdrawOut,
               responses={404: {"description": "no such utterance"}, 409: {"description": "withdrawn already"}})
async def withdraw_utterance(index: int, live: LiveSessionDep, settings: SettingsDep) -> WithdrawOut:
    """Take utterance ``index`` back (issue 5, retraction): stored as a ``withdraw`` event like any other, so a
    replay repeats it; its factors leave every particle and the marginals return to their values without it."""
    before = await read_fresh(live, settings, region_snapshot)
    with live.append_lock:
        seq, t = append_undo(live, live.withdrawals, index, "utterance", lambda t: WithdrawEvent(t=t, utterance=index))
    after = await read_fresh(live, settings, region_snapshot)
    changes = region_changes(before, after) if before else []
    return WithdrawOut(seq=seq, t=t, utterance=index, regions_changed=moved_regions(before, after) if before else [],
                       changes=changes, message=change_sentence(changes))


def utterance_records(groundings: list[dict[str, Any]], *, language: bool) -> list[UtteranceRecord]:
    """The mapper's utterances with their parse (the mapper's, made once) and a rejection's sentence."""
    out = []
    for g in groundings:
        if language:
            parse, reason = g["parse"], parse_reason(g["parse"])
        else:
            parse, reason = None, "language: off for this session"
        understood = parse is not None and reason is None
        message = "" if understood else rejection_message(reason, g["text"], language=language)
        out.append(UtteranceRecord(**{**g, "parse": parse}, understood=understood, reason=reason, message=message))
    return out


@router.get("/{session_id}/utterances", response_model=list[UtteranceRecord])
async def list_utterances(live: LiveSessionDep, settings: SettingsDep) -> list[UtteranceRecord]:
    """Every utterance of the session in order (posted ones and those of uploaded logs), with its parse, its
    grounding in the ML particle and whether it was taken back."""
    groundings = await read_fresh(live, settings, utterance_groundings)
    return await asyncio.to_thread(utterance_records, groundings, language=live.row.language)


@router.post("/{session_id}/log", status_code=202, response_model=JobCreated)
def post_log(
    live: LiveSessionDep, store: StoreDep, jobs: JobsDep, settings: SettingsDep, signer: SignerDep,
    file: Annotated[UploadFile, File()],
    camera_topic: Annotated[str | None, Form(description="extension: a bag's Image or CompressedImage topic to "
                                             "read (default: the first camera topic)")] = None,
) -> JobCreated:  # fmt: skip
    """Upload a whole log; it is replayed into the session in the background (``/api/jobs/{job}``). Camera frames
    that do not decode are skipped and named in the job's ``skipped_frames``."""
    filename = file.filename or ""
    suffix = log_suffix(filename)
    if suffix is None:
        raise HTTPException(422, f"file: {filename!r} is not a known log kind (expected {', '.join(LOG_SUFFIXES)})")
    try:
        name, size = store.put_blob(file.file, suffix=suffix, limit=settings.max_upload_bytes)
    except ValueError as exc:
        raise HTTPException(413, f"file: {exc}") from None
    params: dict[str, Any] = {"filename": filename, "bytes": size}
    if camera_topic:
        params["camera_topic"] = camera_topic
    job = jobs.create("log", session=live.row.id, blob=name, params=params)
    ticket, _ = signer.issue(f"job:{job}")
    return JobCreated(job=job, events_url=f"/api/jobs/{job}/events?ticket={ticket}")


@router.post("/{session_id}/finish", response_model=SessionOut)
async def finish_session(live: LiveSessionDep, registry: RegistryDep, settings: SettingsDep) -> SessionOut:
    """End of the tour: the current region is closed as ``semmap map`` does at the end of its input."""
    with live.append_lock:
        last = live.store.records(live.row.id, live.next_seq - 1, live.next_seq)
        if not last or last[0][1] != FINISH:
            live.append([FINISH_RECORD])
    await wait_applied(live, settings)
    return session_out(registry, live.row.id)
