"""The ``log`` job: replay an uploaded log (tour archive, CARMEN, ROS bag, MCAP) into a session.

Events are appended to the session in batches, each batch committed together with the job's
offset in the log, so a job interrupted by a crash resumes exactly after the last committed
batch and the session ends with the same records as an uninterrupted run. A log continuing a
session that already has events ("the robot comes back another day") is shifted in time to
start one second after the session's last event, since events must not go back in time.

A session whose profile estimates the laser-odometry delay from the whole log (``nodes.odometry_delay_auto``, the
``robust`` profile) and that has no records yet estimates it from the upload first, as ``semmap map --profile P``
does (:func:`mapping.odometry_delay.with_estimated_delay`); the job's ``stage`` says so meanwhile
(:data:`ESTIMATING`). The delay is stored with the session (:meth:`server.store.Store.set_odometry_delay`) before
the first record, so the session, its restarts and its replays map with it.
"""

from __future__ import annotations

import bisect
import json
import math
import pickle
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
import tempfile
import time

from mapping.errors import InputError, SemmapError
from mapping.events import AnyEvent, CorrectionEvent, CorrectionWithdrawEvent, ImageEvent, WithdrawEvent
from mapping.io.archive import extract_archive, is_archive
from mapping.io.sources import open_events, source_kind
from mapping.io.tour_log import resolve_image
from mapping.odometry_delay import with_estimated_delay
from server.jobs import JobContext
from server.live_session import LiveSession, profile_config
from server.registry import SessionRegistry
from server.store import FINISH_RECORD, Record, Store

#: Upload names the log job accepts, by suffix (the blob keeps it so the reader can dispatch).
LOG_SUFFIXES = (".tar.gz", ".tgz", ".tar", ".zip", ".clf.gz", ".log.gz", ".clf", ".log", ".bag", ".mcap", ".jsonl")
BATCH = 50
#: The log job's ``stage`` (job params, ``JobOut.stage``) while it estimates a session's odometry delay, then after.
ESTIMATING, MAPPING = "estimating the odometry delay…", "mapping"


def log_suffix(filename: str) -> str | None:
    name = filename.lower()
    return next((s for s in LOG_SUFFIXES if name.endswith(s)), None)


def make_log_job(registry: SessionRegistry, *, batch_pause: float = 0.0):  # type: ignore[no-untyped-def]
    """The log job's body; ``batch_pause`` is ``Settings.log_batch_pause_seconds``."""

    def run_log(ctx: JobContext) -> dict[str, object]:
        row = ctx.row
        if row.blob is None and "simulate" in row.params:
            # POST .../simulate: the tour is simulated here, in the job, and stored as the job's blob (once: a
            # resumed job finds it), then replayed like an uploaded tour.jsonl.
            from server.simulated_tours import store_simulated_tour

            blob, size = store_simulated_tour(registry.store, **row.params["simulate"])
            ctx.check_cancel()
            row = ctx.row = replace(row, blob=blob, params={**row.params, "bytes": size})
            registry.store.update_job(ctx.id, blob=blob, params=json.dumps(row.params))
        with registry.using(row.session or "") as live:  # in use: not unloaded while the job replays into it
            if live is None:
                raise SemmapError(f"session: {row.session} no longer exists")
            path = registry.store.blob_path(row.blob or "")
            label = str(row.params.get("filename", path.name))
            # In the data folder's tmp/, which the next start sweeps if the server is killed mid-extraction.
            with tempfile.TemporaryDirectory(prefix="log-", dir=registry.store.tmp_dir) as tmp:
                try:
                    source = extract_archive(path, tmp) if is_archive(path) else path
                    return _replay(ctx, live, registry, source, label, batch_pause=batch_pause, frames=Path(tmp))
                except SemmapError as exc:
                    # Name the upload, not the blob or the temporary folder it was unpacked to.
                    raise SemmapError(str(exc).replace(str(path), label).replace(tmp, label)) from None

    return run_log


def _still_there(registry: SessionRegistry, live: LiveSession) -> None:
    if registry.loaded(live.row.id) is not live:
        raise SemmapError(f"session: {live.row.id} was deleted during the replay")


def _image_blob(store: Store, root: Path, file: str, limit: int) -> str:
    """An image of the log stored as a blob; the event then names the blob (as a posted image would)."""
    image = resolve_image(root, file, where="image", line=0)
    with image.open("rb") as fh:
        head = fh.read(8)
        fh.seek(0)
        suffix = ".png" if head.startswith(b"\x89PNG") else ".jpg"
        name, _ = store.put_blob(fh, suffix=suffix, limit=limit)
    return name


def _check_withdrawals(live: LiveSession, batch: list[Record], label: str, first: int) -> None:
    """A withdraw of the log that no longer names a live utterance of the session (utterances posted by another
    client during the replay moved the numbering) fails the job before it is stored."""
    bad = live.withdrawals.first_error(r.event for r in batch)
    if bad is not None:
        raise SemmapError(f"{label}: event {first + bad[0] + 1}: utterance: {bad[1]}")
    bad = live.corrections.first_error(r.event for r in batch)
    if bad is not None:
        raise SemmapError(f"{label}: event {first + bad[0] + 1}: correction: {bad[1]}")


def _spooled(spool: Path, count: int) -> Iterator[AnyEvent]:
    """The ``count`` events :func:`_replay` spooled, in order."""
    with spool.open("rb") as fh:
        for _ in range(count):
            yield pickle.load(fh)


def _set_stage(ctx: JobContext, registry: SessionRegistry, stage: str) -> None:
    ctx.row = replace(ctx.row, params={**ctx.row.params, "stage": stage})
    registry.store.update_job(ctx.id, params=json.dumps(ctx.row.params))


def _estimated_delay(ctx: JobContext, live: LiveSession, registry: SessionRegistry, spool: Path,
                     total: int) -> float | None:
    """The odometry delay the session maps with: the stored one, else (a profile with ``nodes.odometry_delay_auto``
    and no records yet) the one :func:`with_estimated_delay` finds in the spooled log, stored before any record;
    None when the session maps without (its profile's ``nodes.odometry_delay_s``: records came first, posted live)."""
    with live.append_lock:
        if live.row.odometry_delay_s is not None or live.next_seq:
            return live.row.odometry_delay_s
    config = profile_config(live.row, camera_model=live.camera_model)
    if not config.nodes.odometry_delay_auto:
        return None
    _set_stage(ctx, registry, ESTIMATING)
    delay = with_estimated_delay(config, _spooled(spool, total)).nodes.odometry_delay_s
    ctx.check_cancel()
    _still_there(registry, live)
    with live.append_lock:
        if live.next_seq:  # records were posted meanwhile and mapped without: the session keeps mapping so
            return None
        live.set_odometry_delay(delay)
    return delay


class _MappedProgress:
    """The job's progress: the share of the log's events the session's *mapper* has applied, not only stored.

    Each stored batch leaves a mark (the session's ``next_seq`` after it, the log's events through it); the
    progress is the last mark at or below ``LiveSession.applied``. Events stored by an earlier run of the job
    (a resumed replay) lie below the session's ``next_seq`` when this run starts."""

    def __init__(self, ctx: JobContext, live: LiveSession, total: int, stored_before: int) -> None:
        self._ctx, self._live, self._total = ctx, live, max(total, 1)
        self._seqs, self._events = [live.next_seq], [stored_before]
        self._reported = -1.0

    def stored(self, first_seq: int, records: int, events: int) -> None:
        """A batch of ``records`` stored from ``first_seq`` on, the log's first ``events`` events in by then."""
        self._seqs.append(first_seq + records)
        self._events.append(events)
        self.report()

    def report(self) -> None:
        at = bisect.bisect_right(self._seqs, self._live.applied) - 1
        fraction = self._events[at] / self._total if at >= 0 else 0.0
        if fraction != self._reported:
            self._ctx.progress(fraction)
            self._reported = fraction

    def wait_mapped(self, registry: SessionRegistry) -> None:
        """Until the mapper has applied every stored record (the job is ``done`` only then); cancellable."""
        while not self._live.wait(self._seqs[-1], timeout=0.5):
            self._ctx.check_cancel()
            _still_there(registry, self._live)
            self.report()
        self.report()


def _replay(
    ctx: JobContext, live: LiveSession, registry: SessionRegistry, source: Path, label: str, *,
    batch_pause: float = 0.0, frames: Path,
) -> dict[str, object]:
    """Append the events of ``source`` (a tour folder or a log file) after ``ctx.row.offset`` in batches.

    A bag's camera frames are written under ``frames`` (``frames/images/``) and stored as blobs like a tour's.
    A camera frame that is missing or does not decode is skipped, named in the result's ``skipped_frames``;
    a resumed job reads the log again and skips the same frames, so the job's offsets count the same events."""
    row = ctx.row
    bag = source_kind(source) == "rosbag"
    root = frames if bag else (source if source.is_dir() else source.parent)
    camera = row.params.get("camera_topic")

    # The log is read (parsed, validated, its frames decoded) once, into a spool of typed events in the job's
    # temporary folder; the replay below reads the spool back (pickled events: no parse) after counting them.
    skipped: list[InputError] = []
    total, first_t = 0, 0.0
    with tempfile.NamedTemporaryFile(dir=frames, prefix="events-", suffix=".pickle", delete=False) as fh:
        spool = Path(fh.name)
        for ev in open_events(source, image_dir=frames / "images" if bag else None, decode_images=True,
                              topics={"camera": camera} if camera else None, bad_frames=skipped):
            first_t = ev.t if total == 0 else first_t
            total += 1
            pickle.dump(ev, fh, protocol=pickle.HIGHEST_PROTOCOL)
    delay = _estimated_delay(ctx, live, registry, spool, total)
    if "stage" in ctx.row.params:
        _set_stage(ctx, registry, MAPPING)
    row = ctx.row
    shift = row.params.get("time_shift")
    base = int(row.params.get("utterance_offset") or 0)
    corrections = int(row.params.get("correction_offset") or 0)
    continues = bool(row.params.get("continues"))
    if shift is None:
        # Decided once, at the first start, and kept in the job's params for a resumed run. A withdraw event counts
        # the log's own utterances: they follow the session's, so their indices shift by that many (and so do the
        # indices of a withdraw_correction).
        with live.append_lock:
            shift = max(0.0, live.last_t + 1.0 - first_t) if math.isfinite(live.last_t) else 0.0
            base, corrections = live.withdrawals.utterances, len(live.corrections.made)
            continues = live.next_seq > 0
        params = {**row.params, "time_shift": shift, "utterance_offset": base, "correction_offset": corrections,
                  "continues": continues}
        registry.store.update_job(ctx.id, params=json.dumps(params))
    offset = row.offset
    progress = _MappedProgress(ctx, live, total, min(offset, total))
    if offset > total:  # the finish record is already in
        progress.wait_mapped(registry)
        return {"session": live.row.id, "events": total, "odometry_delay_s": delay}
    # A paced replay (``speed`` tour seconds per wall second) lets a viewer watch the tour unfold.
    speed = float(row.params.get("speed") or 0.0)
    size = 5 if speed else BATCH
    wall0, tour0 = time.monotonic(), None
    batch: list[Record] = []
    for i, ev in enumerate(_spooled(spool, total)):
        if i < offset:
            continue
        if speed:
            tour0 = ev.t if tour0 is None else tour0
            ahead = (ev.t - tour0) / speed - (time.monotonic() - wall0)
            if ahead > 0:
                ctx.sleep(ahead)  # woken at once by a cancel
        update: dict[str, object] = {}
        if isinstance(ev, ImageEvent):
            update["file"] = _image_blob(registry.store, root, ev.file, limit=1 << 30)
        if shift:
            update["t"] = ev.t + shift
        if isinstance(ev, WithdrawEvent):
            update["utterance"] = ev.utterance + base
        if isinstance(ev, CorrectionWithdrawEvent):
            update["correction"] = ev.correction + corrections
        if isinstance(ev, CorrectionEvent) and continues:  # its anchors are the log's node ids, not the session's
            raise SemmapError(f"{label}: event {i + 1}: correction: a log's corrections name its own nodes; upload "
                              "it into a new session")
        batch.append(Record.of(ev.model_copy(update=update) if update else ev))
        if len(batch) == size:
            ctx.check_cancel()
            _still_there(registry, live)
            with live.append_lock:
                _check_withdrawals(live, batch, label, i + 1 - len(batch))
                first = live.append(batch, job=(ctx.id, i + 1))
            progress.stored(first, len(batch), i + 1)
            batch = []
            if batch_pause:
                ctx.sleep(batch_pause)
    ctx.check_cancel()
    _still_there(registry, live)
    with live.append_lock:
        _check_withdrawals(live, batch, label, total - len(batch))
        first = live.append([*batch, FINISH_RECORD], job=(ctx.id, total + 1))
    progress.stored(first, len(batch) + 1, total)
    progress.wait_mapped(registry)
    named = [str(e).replace(str(frames), label).replace(str(source), label) for e in skipped]
    return {"session": live.row.id, "events": total, "time_shift": shift, "source": label, "skipped_frames": named,
            "odometry_delay_s": delay}
