"""Region matches of a proposal round in a second process (mapping/filter/match_workers.py): same results, robust."""

from __future__ import annotations

import io
import json
import multiprocessing as mp
import pickle
import signal
import struct
import subprocess
import sys
import time

import numpy as np
import pytest
from two_room_world import drive, two_rooms

from mapping.config import ParticleConfig, RegionConfig, RegionMatchConfig, ScanMatchConfig, SemmapConfig
from mapping.filter import match_workers
from mapping.filter.region_matching import MatchRequest, RegionMatcher
from mapping.map_export import semantic_map
from mapping.semantic_graph import SemanticGraphMapper

DIGEST = "sha256:" + "0" * 64
REVISIT_PATH = [(1.5, 1.5), (4, 3), (5.5, 3), (8, 3), (11.5, 2.5), (11.5, 4.5), (8.5, 4.5), (8, 3), (4, 3), (1.5, 2.0), (1.5, 4.5), (4.5, 4.5)]


def _config(workers: int) -> SemmapConfig:
    return SemmapConfig(
        particles=ParticleConfig(count=10, seed=0), regions=RegionConfig(alpha=20.0),
        region_match=RegionMatchConfig(workers=workers),
    )  # fmt: skip


@pytest.fixture(scope="module")
def revisit_events():
    occ, _ = two_rooms()
    events, _, _ = drive(occ, REVISIT_PATH, seed=1)
    return events


def test_two_processes_give_the_same_map_as_one(revisit_events) -> None:
    one = SemanticGraphMapper(_config(1)).run(revisit_events)
    before = match_workers.STATS["remote_jobs"]
    two = SemanticGraphMapper(_config(2)).run(revisit_events)
    assert match_workers.STATS["remote_jobs"] > before, "no match ran in the worker: the test would prove nothing"
    two_doc, one_doc = (json.loads(semantic_map(m, input_digest=DIGEST).to_json()) for m in (two, one))
    assert two_doc["provenance"]["config"]["region_match"]["workers"] == 2
    two_doc["provenance"]["config"]["region_match"]["workers"] = 1
    assert two_doc == one_doc
    for a, b in zip(one.particles, two.particles, strict=True):
        assert a.topology.region_of == b.topology.region_of and a.topology.accepted == b.topology.accepted
        np.testing.assert_array_equal(a.est, b.est)
        assert a.cumulative == b.cumulative


def _round_requests(events) -> tuple[RegionMatcher, list[MatchRequest]]:
    """The region matcher of the revisit tour (two processes) and one round: the last region against three earlier stretches."""
    mapper = SemanticGraphMapper(_config(2)).run(events)
    p = mapper.ml_particle()
    n = len(mapper.nodes)
    cur = list(range(n - 6, n))
    refs = [list(range(0, 6)), list(range(3, 9)), list(range(6, 12))]
    return mapper.evidence.matching, [MatchRequest(cur, ref, p.est, (2.0, 30.0)) for ref in refs]


def test_a_round_equals_the_matches_asked_one_at_a_time(revisit_events) -> None:
    matcher, requests = _round_requests(revisit_events)
    # Both verdicts by construction, not by the CPU's rounding: the last region against itself from the
    # identity guess (every probe point lies on the reference), and against the first stretch from a guess
    # 100 m off (the ±2 m search and the 0.5 m ICP gate cannot reach it: no point within COVER_DISTANCE).
    last = requests[0]
    far = last.est.copy()
    far[last.cur, :2] += 100.0
    requests += [
        MatchRequest(last.cur, last.cur, last.est, last.window), MatchRequest(last.cur, last.ref, far, last.window),
    ]  # fmt: skip
    matcher._matches.clear()
    before = match_workers.STATS["remote_jobs"]
    batch = matcher.match_regions_many(requests)
    assert match_workers.STATS["remote_jobs"] > before
    matcher._matches.clear()
    for req, got in zip(requests, batch, strict=True):
        single = matcher.match_regions(req.cur, req.ref, req.est, window=req.window)
        assert single is not got
        np.testing.assert_array_equal(single.result.pose, got.result.pose)
        np.testing.assert_array_equal(single.result.information, got.result.information)
        assert (single.result.converged, single.result.fitness, single.result.reason) == (
            got.result.converged, got.result.fitness, got.result.reason,
        )  # fmt: skip
    itself, no_overlap = batch[-2:]
    assert itself.result.converged, itself.result.reason
    assert not no_overlap.result.converged
    assert "only 0.00 of the cloud over the other region" in no_overlap.result.reason


def test_a_dead_worker_hands_its_job_back_with_a_warning(revisit_events, monkeypatch) -> None:
    matcher, requests = _round_requests(revisit_events)
    jobs = [matcher._job(matcher._plan(r)) for r in requests]
    expected = [matcher._run_local(j) for j in jobs]
    (worker,) = match_workers._workers(1)
    worker.proc.kill()
    worker.proc.wait()
    monkeypatch.setattr(match_workers, "_DISABLED", [])
    with pytest.warns(RuntimeWarning, match=r"region matches run in one process from now on: .*worker"):
        got = match_workers.run_round(jobs, matcher._run_local, workers=2)
    assert [np.array_equal(a[0].pose, b[0].pose) for a, b in zip(got, expected)] == [True] * len(jobs)
    assert match_workers._DISABLED and match_workers._WORKERS == []
    # Once disabled, rounds run here without trying a worker.
    assert len(match_workers.run_round(jobs, matcher._run_local, workers=2)) == len(jobs)
    assert match_workers._WORKERS == []


def test_the_worker_loop_reports_a_failing_job_and_stops_at_eof() -> None:
    cfg = ScanMatchConfig()
    verdict = match_workers.MatchVerdict(0.1, 1.0, False, 0.45)
    bad = match_workers.MatchJob(np.zeros((5, 3)), np.zeros((5, 2)), np.zeros(3), cfg, verdict)  # 3-column cloud
    body = pickle.dumps(bad)
    out = io.BytesIO()
    match_workers.serve(io.BytesIO(struct.pack("<Q", len(body)) + body), out)
    out.seek(0)
    status, text = pickle.loads(match_workers._read_frame(out))
    assert status == "error" and "Traceback" in text
    assert match_workers._read_frame(out) is None  # one reply, then the loop ended at EOF


def _child_workers(queue) -> None:  # type: ignore[no-untyped-def]
    queue.put(match_workers.resolve_workers(None))


def test_a_multiprocessing_child_matches_in_its_own_process() -> None:
    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_child_workers, args=(queue,))
    proc.start()
    # A spawned child imports numpy, scipy and gtsam afresh: at load 15 on two cores that took over 60 s.
    assert queue.get(timeout=600) == 1
    proc.join(timeout=600)
    assert match_workers.resolve_workers(3) == 3 and match_workers.resolve_workers(None) >= 1


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/status") as f:
            state = next(line for line in f if line.startswith("State:"))
    except (FileNotFoundError, ProcessLookupError):
        return False
    return "Z" not in state.split()[1]  # a zombie has exited


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_worker_ends_with_its_parent_even_after_kill_9() -> None:
    script = (
        "from mapping.filter import match_workers; w = match_workers._workers(1)[0]; "
        "print(w.proc.pid, flush=True); import time; time.sleep(120)"
    )
    parent = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        worker = int(parent.stdout.readline())  # type: ignore[union-attr]
        assert _alive(worker)
        parent.send_signal(signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + 10.0
        while _alive(worker) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(worker), f"worker {worker} outlived its killed parent"
    finally:
        parent.kill()
