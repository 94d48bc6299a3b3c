"""Taking an utterance back with a ``withdraw`` event (issue 5, retraction; the tour-log extension in docs/io.md)."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.config import LanguageConfig, ParticleConfig, SemmapConfig, SimulationConfig
from mapping.events import AnyEvent, ScanEvent, UtteranceEvent, WithdrawEvent
from mapping.semantic_graph import SemanticGraphMapper
from mapping.simulation import generated_floor, simulate_tour


@pytest.fixture(scope="module")
def events() -> list[AnyEvent]:
    floor = generated_floor(seed=2)
    return list(simulate_tour(floor, config=SimulationConfig(tour_rooms=2), rng=np.random.default_rng(2)).events)


def _map(events: list[AnyEvent], **language: object) -> SemanticGraphMapper:
    cfg = SemmapConfig(particles=ParticleConfig(count=4, seed=0), language=LanguageConfig(**language))
    return SemanticGraphMapper(cfg).run(events)


def _insert_after_scan(events: list[AnyEvent], k: int, extra: list[AnyEvent]) -> list[AnyEvent]:
    scans = [i for i, e in enumerate(events) if isinstance(e, ScanEvent)]
    at = scans[k] + 1
    return events[:at] + [e.model_copy(update={"t": events[scans[k]].t}) for e in extra] + events[at:]


def _index_of_new(events: list[AnyEvent], k: int) -> int:
    scans = [i for i, e in enumerate(events) if isinstance(e, ScanEvent)]
    return sum(isinstance(e, UtteranceEvent) for e in events[: scans[k] + 1])


@pytest.mark.parametrize("text", ["this is the laboratory", "the lounge is down the hall"])
def test_a_withdrawn_utterance_leaves_the_map_as_if_never_said(events: list[AnyEvent], text: str) -> None:
    k = 150
    idx = _index_of_new(events, k)
    said = _insert_after_scan(events, k, [UtteranceEvent(t=0.0, text=text)])
    taken_back = _insert_after_scan(events, k, [UtteranceEvent(t=0.0, text=text), WithdrawEvent(t=0.0, utterance=idx)])
    plain, kept, back = _map(events), _map(said), _map(taken_back)
    assert [h.key for h in back.narration.heard.values() if h.withdrawn] == [f"utterance:{idx}"]  # type: ignore[attr-defined]
    differs = False
    for p, q, w in zip(plain.particles, back.particles, kept.particles):
        assert p.topology.region_of == q.topology.region_of and p.topology.accepted == q.topology.accepted
        for r in p.topology.regions():
            assert np.allclose(p.semantics.label_distribution(r), q.semantics.label_distribution(r), atol=1e-9)
            if r in w.topology.members:
                differs |= not np.allclose(p.semantics.label_distribution(r), w.semantics.label_distribution(r))
    assert differs  # kept, the utterance does change the map (so the check above can fail)


def test_withdraw_of_an_unheard_or_withdrawn_utterance_is_refused(events: list[AnyEvent]) -> None:
    m = SemanticGraphMapper(SemmapConfig(particles=ParticleConfig(count=2, seed=0)))
    for e in events[:200]:
        m.push(e)
    heard = len(m.utterances)
    with pytest.raises(ValueError, match=f"withdraw: utterance {heard} is not one of the {heard} heard"):
        m.push(WithdrawEvent(t=events[199].t, utterance=heard))
    m.push(UtteranceEvent(t=events[199].t, text="this is the kitchen"))
    m.push(WithdrawEvent(t=events[199].t, utterance=heard))
    with pytest.raises(ValueError, match=f"withdraw: utterance {heard} was withdrawn already"):
        m.push(WithdrawEvent(t=events[199].t, utterance=heard))
    # language off: recorded, nothing to retract
    off = SemanticGraphMapper(SemmapConfig(particles=ParticleConfig(count=2, seed=0), language=LanguageConfig(enabled=False)))
    for e in [*events[:200], UtteranceEvent(t=events[199].t, text="this is the kitchen"),
              WithdrawEvent(t=events[199].t, utterance=heard)]:
        off.push(e)
    assert list(off.withdrawn) == [heard]


@pytest.mark.parametrize("pose", ["odometry", "node"])
def test_an_utterance_is_grounded_at_the_odometry_pose_of_its_time(events: list[AnyEvent], pose: str) -> None:
    """``utterance_pose``: the offset from the latest node to the utterance is the odometry travelled since that
    node (the latest reading at the utterance's time), in the node's frame; "node" grounds at the node itself."""
    from mapping.events import OdometryEvent
    from mapping.geometry import between

    m = SemanticGraphMapper(SemmapConfig(particles=ParticleConfig(count=2, seed=0),
                                         language=LanguageConfig(utterance_pose=pose)))  # type: ignore[arg-type]
    last_odom = None
    checked = 0
    for e in events:
        if isinstance(e, UtteranceEvent) and m.nodes:
            node = m.nodes[-1]
            m.push(e)
            h = m.narration.heard[f"utterance:{len(m.utterances) - 1}"]  # type: ignore[attr-defined]
            if pose == "node":
                assert h.offset is None
            else:
                assert last_odom is not None
                np.testing.assert_allclose(h.offset, between(node.odom, last_odom.pose), atol=1e-12)
            checked += 1
            continue
        if isinstance(e, OdometryEvent):
            last_odom = e
        m.push(e)
    assert checked >= 3
