"""The free-space conflict of submap verification in 'runs' mode (issue 18 item 2): scattered returns where the
other pass saw free space (people walking, clutter moved) do not refuse a true revisit; a wall there does."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from loop_worlds import TWIN_B, ring_corridor, twin_path, twin_room_regions, twin_rooms
from two_room_world import RES, drive

from mapping.config import ClosureConfig, ParticleConfig, SemmapConfig
from mapping.events import AnyEvent, ScanEvent
from mapping.filter.closure_submaps import SubmapVerdict, SubmapVerifier
from mapping.geometry import between
from mapping.semantic_graph import SemanticGraphMapper
from mapping.simulation.raycast import cast_rays

# Up the ring corridor's left side, along its top and back: the way back revisits the left side.
OUT_AND_BACK = [(1.5, 1.5), (1.5, 13.5), (8.0, 13.5), (1.5, 13.5), (1.5, 1.5)]
PEOPLE = [(1.0, 3.5), (2.0, 4.7), (1.1, 5.9), (1.9, 7.1), (1.0, 8.3), (2.0, 9.5), (1.1, 10.7), (1.9, 11.9)]


def _cell(occ: np.ndarray, x: float, y: float) -> tuple[int, int]:
    return occ.shape[0] - int(y / RES) - 1, int(x / RES)


def _people(occ: np.ndarray) -> np.ndarray:
    """Eight people (0.25 m blobs, more than 1 m apart) in the corridor's left side, 0.4 m or more from its walls."""
    out = occ.copy()
    for x, y in PEOPLE:
        r, c = _cell(out, x, y)
        out[r - 2 : r + 3, c - 2 : c + 3] = True
    return out


def _wall(occ: np.ndarray) -> np.ndarray:
    """A 1.6 m partition along the corridor's left side (x = 2.0, y 6.0-7.6), where the first pass saw free space."""
    out = occ.copy()
    r0, c = _cell(out, 2.0, 7.6)
    r1, _ = _cell(out, 2.0, 6.0)
    out[r0 : r1 + 1, c - 1 : c + 1] = True
    return out


def _tour(changed: Callable[[np.ndarray], np.ndarray]) -> tuple[list[AnyEvent], np.ndarray, np.ndarray, float]:
    """The out-and-back tour; on the way back (after ``t_back``) the scans see ``changed`` instead of the corridor."""
    occ = ring_corridor()
    events, t, truth = drive(occ, OUT_AND_BACK)
    t_back = float(t[int(np.flatnonzero(np.hypot(truth[:, 0] - 8.0, truth[:, 1] - 13.5) < 0.05)[0])])
    rng = np.random.default_rng(1)
    angles = np.linspace(-math.pi / 2, math.pi / 2, 181)
    out: list[AnyEvent] = []
    for ev in events:
        if isinstance(ev, ScanEvent) and ev.t > t_back:
            k = int(np.searchsorted(t, ev.t - 2e-3))
            r = cast_rays(changed(occ), RES, truth[k, :2], truth[k, 2] + angles, max_range=30.0)
            ev = ev.model_copy(update={"ranges": np.where(np.isfinite(r), r + rng.normal(0.0, 0.01, r.size), np.inf)})
        out.append(ev)
    return out, t, truth, t_back


def _mapped(changed: Callable[[np.ndarray], np.ndarray]) -> tuple[SemanticGraphMapper, np.ndarray, float]:
    """The tour mapped with one particle; the true pose of each node and the time the way back starts."""
    events, t, truth, t_back = _tour(changed)
    closures = ClosureConfig(submap_fitness=0.5)
    mapper = SemanticGraphMapper(SemmapConfig(particles=ParticleConfig(count=1, seed=0), closures=closures)).run(events)
    return mapper, truth[np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)], t_back


@pytest.fixture(scope="module")
def people_tour() -> tuple[SemanticGraphMapper, np.ndarray, float]:
    return _mapped(_people)


def _revisits(tour: tuple[SemanticGraphMapper, np.ndarray, float], mode: str) -> list[SubmapVerdict]:
    """Verdicts of the true revisits: each node of the way back along the left side on the nearest node of the way
    out, at their true relative pose."""
    mapper, at, t_back = tour
    nt = np.array([n.t for n in mapper.nodes])
    cfg = SemmapConfig(particles=ParticleConfig(count=1, seed=0),
                       closures=ClosureConfig(submap_fitness=0.5, conflict_mode=mode))
    verifier = SubmapVerifier(cfg, mapper.evidence.store)
    out_nodes = np.flatnonzero((nt < t_back) & (at[:, 1] < 12.5))
    verdicts = []
    for cur in np.flatnonzero((nt > t_back) & (at[:, 0] < 2.5) & (at[:, 1] > 4.0) & (at[:, 1] < 11.0)):
        ref = int(out_nodes[np.argmin(np.hypot(*(at[out_nodes, :2] - at[cur, :2]).T))])
        verdicts.append(verifier.verify(ref, int(cur), between(at[ref], at[cur]), 2.0))
    assert len(verdicts) >= 5
    return verdicts


@pytest.mark.parametrize("mode", ["share", "runs"])
def test_people_in_the_corridor_refuse_the_revisit_only_by_share(people_tour, mode: str) -> None:
    """Eight people on the way back put up to a third of a scan where the way out saw free space: the 'share'
    measure refuses every true revisit for conflict; 'runs' sees no contradicting run longer than a person and
    refuses none for conflict (a corridor cell may still be ambiguous)."""
    verdicts = _revisits(people_tour, mode)
    assert all(v.node_conflict > 0.1 for v in verdicts)  # the clutter is there, beyond today's per-scan limit
    assert all(v.run < 0.6 and v.node_run < 0.6 for v in verdicts)  # in runs no longer than a person
    if mode == "share":
        assert not any(v.accepted for v in verdicts)
        assert all("conflicts" in v.reason for v in verdicts)
    else:
        assert not any("conflict" in v.reason for v in verdicts), [v.reason for v in verdicts]
        assert sum(v.accepted for v in verdicts) >= len(verdicts) - 1, [v.reason for v in verdicts]


def test_a_wall_where_the_other_pass_saw_free_space_refuses_the_revisit_in_runs_mode() -> None:
    """A 1.6 m partition on the way back where the way out saw the corridor free is a contradicting wall: 'runs'
    refuses the revisits whose submaps see it."""
    verdicts = _revisits(_mapped(_wall), "runs")
    assert any(not v.accepted and "run of" in v.reason for v in verdicts)
    assert max(max(v.run, v.node_run) for v in verdicts) >= ClosureConfig().conflict_run


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_identical_rooms_are_kept_apart_in_runs_mode(seed: int) -> None:
    """The twin rooms of test_loop_closure.py, with the odometry model loosened so PCM admits the look-alike: the
    'runs' measure still refuses it in every particle (the corridor's end wall, where the other room's corridor
    was seen going on, is a contradicting run of about 1.2-1.4 m beside the 0.3 m clearance)."""
    events, t, truth = drive(twin_rooms(), twin_path())
    loose = {"place_recognition.enabled": True, "closures.pcm_chi2": 16.3, "closures.odometry_sigma_scale": 50.0,
             "closures.submap_fitness": 0.5, "closures.conflict_mode": "runs"}
    config = SemmapConfig(particles=ParticleConfig(count=3, seed=seed)).with_overrides(loose)
    mapper = SemanticGraphMapper(config).run(events)
    at = truth[np.searchsorted(t, np.array([n.t for n in mapper.nodes]) - 1e-3)]
    in_a, in_b = at[:, 0] < 6.5, at[:, 0] > TWIN_B
    for p in mapper.particles:
        links = [f.keys for f in p.poses.factors if f.kind == "constraint"]
        assert not any((in_a[a] and in_b[b]) or (in_b[a] and in_a[b]) for a, b in links)
        # The twin rooms never share a region (the corridor's pieces may merge: merge.uniform_hall, at the end).
        rooms_a, rooms_b = twin_room_regions(p.topology.region_of, at)
        assert rooms_a and rooms_b and not rooms_a & rooms_b, (rooms_a, rooms_b)
