"""The chain tests' what-if on a closure audit's closures (benchmarks/mapping/chain_verification.py): on a precise
chain, PCM at the motion model's own sigmas refutes a look-alike 3 m off, which a chain as loose as drifting wheels
need keeps."""

from __future__ import annotations

import math

import numpy as np

from benchmarks.mapping.chain_verification import verdicts
from mapping.geometry import between, compose


def _candidate(a: int, b: int, pose: np.ndarray, truth: np.ndarray) -> dict:  # type: ignore[type-arg]
    e = between(truth, pose)
    return {"ref_node": a, "cur_node": b, "pose": pose.tolist(), "proposal": "edge", "accepted": 1, "held_by_ml": True,
            "truth": {"error_m": float(np.hypot(e[0], e[1])), "error_deg": abs(math.degrees(e[2]))}}


def test_pcm_on_a_precise_chain_refutes_the_look_alike_and_keeps_the_revisit() -> None:
    # A 10 m square driven twice in 0.5 m steps (the dead-reckoned chain is the truth: a laser odometry's precision).
    steps = [np.array([0.5, 0.0, math.pi / 2 if k % 20 == 19 else 0.0]) for k in range(160)]
    poses = [np.zeros(3)]
    for s in steps:
        poses.append(compose(poses[-1], s))
    chain = np.array(poses)
    true = {(a, a + 80): between(chain[a], chain[a + 80]) for a in (2, 5, 8, 11)}
    cands = [_candidate(a, b, z, z) for (a, b), z in true.items()]
    # Node 92 (the second lap's corridor) matched onto node 6 as if it stood 3 m further on: another stretch alike.
    wrong = compose(between(chain[6], chain[92]), np.array([3.0, 0.0, 0.0]))
    cands.append(_candidate(6, 92, wrong, between(chain[6], chain[92])))
    rows = {(r["scale"], r["set"]): r for r in verdicts(cands, chain, scales=(50.0, 1.0), chi2=16.3)}
    tight, loose = rows[(1.0, "accepted")], rows[(50.0, "accepted")]
    assert (tight["right"], tight["wrong"], tight["wrong_far"]) == (4, 1, 1)
    assert (tight["pcm_refuted_right"], tight["pcm_refuted_wrong"], tight["pcm_kept_far"]) == (0, 1, [])
    assert loose["pcm_kept_far"] == [[6, 92]]  # a chain as loose as drifting wheels need admits it
