"""``/api/sessions/{id}/corrections`` (issue 20 item 4): a person corrects the map, as evidence on every particle, and
undoes it. Each is stored as an event like any other (``correction``, ``withdraw_correction``: docs/io.md), so a
restart replays it; mapping.corrections says what each does to the particles.
"""

from __future__ import annotations

import math

from fastapi import APIRouter, HTTPException

from mapping.events import CorrectionEvent, CorrectionWithdrawEvent
from mapping.language.spoken_corrections import spoken_correction
from server.corrections import CorrectionIn, CorrectionOut, correction_anchors, correction_rows, correction_sentence
from server.deps import Authorized, LiveSessionDep, SettingsDep
from server.live_session import LiveSession
from server.models import UtteranceOut
from server.narration_view import region_snapshot
from server.replies import change_sentence, moved_regions, region_changes
from server.routes.sessions import append_undo, read_fresh, wait_applied
from server.settings import Settings
from server.store import Record
from server.views import current_region

router = APIRouter(prefix="/api/sessions", tags=["corrections"], dependencies=[Authorized])


async def post_correction_record(live: LiveSession, settings: Settings, body: CorrectionIn, *,
                                 fields: dict | None = None) -> CorrectionOut:
    """Translate the named regions into node sets on the map as it is now (unless ``fields`` holds them already),
    store the event, wait until it is applied."""
    if fields is None:
        fields = await read_fresh(live, settings, correction_anchors, body.model_dump(exclude_none=True))
    if fields is None:
        raise HTTPException(409, f"session_id: session {live.row.id!r} has no nodes yet (post scans with odometry)")
    if "error" in fields:
        raise HTTPException(422, fields["error"])
    with live.append_lock:
        t = live.last_t if math.isfinite(live.last_t) else 0.0
        event = CorrectionEvent(t=t, **fields)
        index = len(live.corrections.made)
        seq = live.append([Record.of(event)])
    await wait_applied(live, settings)
    row = correction_rows([event], set())[0].model_copy(update={"index": index, "seq": seq})
    return row.model_copy(update={"message": correction_sentence(row)})


@router.post("/{session_id}/corrections", response_model=CorrectionOut,
             responses={409: {"description": "no nodes yet"}, 422: {"description": "names the bad field"}})
async def post_correction(body: CorrectionIn, live: LiveSessionDep, settings: SettingsDep) -> CorrectionOut:
    """Rename a region, merge two, split one at a node, or say two are not the same place; the answer's ``index``
    undoes it (``DELETE …/corrections/{index}``)."""
    return await post_correction_record(live, settings, body)


@router.get("/{session_id}/corrections", response_model=list[CorrectionOut])
async def list_corrections(live: LiveSessionDep) -> list[CorrectionOut]:
    """Every correction of the session in order, with its anchors and whether it was undone."""
    with live.append_lock:
        made, withdrawn = list(live.corrections.made), set(live.corrections.withdrawn)
    return correction_rows(made, withdrawn)


@router.delete("/{session_id}/corrections/{index}", response_model=CorrectionOut,
               responses={404: {"description": "no such correction"}, 409: {"description": "undone already"}})
async def withdraw_correction(index: int, live: LiveSessionDep, settings: SettingsDep) -> CorrectionOut:
    """Undo correction ``index``: stored as a ``withdraw_correction`` event; the map becomes exactly the one of the
    session without that correction (the mapper is rebuilt from the stored log, mapping.corrections)."""
    with live.append_lock:
        seq, _ = append_undo(live, live.corrections, index, "correction",
                             lambda t: CorrectionWithdrawEvent(t=t, correction=index))
        event = live.corrections.made[index]
    await wait_applied(live, settings)
    row = correction_rows([event], {0})[0].model_copy(update={"index": index, "seq": seq})
    return row.model_copy(update={"message": correction_sentence(row, undo=True)})


async def chat_correction(live: LiveSession, settings: Settings, text: str) -> UtteranceOut | None:
    """The chat's "no, this is the lab" / "this is not the kitchen" (mapping.language.spoken_corrections) as a
    correction of the robot's region (the ML particle's region of the newest node), answered like an utterance; None
    when ``text`` is no such sentence or the correction cannot be made (no node yet, a word the map does not know):
    then it is an utterance like any other."""
    spoken = spoken_correction(text)
    if spoken is None:
        return None
    here = await read_fresh(live, settings, current_region)
    if here is None:
        return None
    body = CorrectionIn(kind=spoken.kind, region=here.region, label=spoken.label)
    fields = await read_fresh(live, settings, correction_anchors, body.model_dump(exclude_none=True))
    if fields is None or "error" in fields:
        return None
    before = await read_fresh(live, settings, region_snapshot)
    row = await post_correction_record(live, settings, body, fields=fields)
    after = await read_fresh(live, settings, region_snapshot)
    changes = region_changes(before, after)
    message = f"{row.message[:-1]} (correction {row.index}). " + change_sentence(changes)
    return UtteranceOut(seq=row.seq or 0, t=row.t, parse=None, understood=True, reason=None,
                        regions_changed=moved_regions(before, after), region=await read_fresh(live, settings,
                                                                                              current_region),
                        utterance=None, changes=changes, message=message.strip(), correction=row)  # fmt: skip
