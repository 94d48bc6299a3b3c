"""Any sequence of adds, observations, splits, merges, labels and retractions leaves the layer's cached
marginals equal to a layer built from scratch with the final regions and the surviving observations."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from mapping.semantics import FactorGraphSemantics

CLASSES = ("room", "hallway", "open_area")


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_incremental_layer_equals_rebuild(seed):
    rng = np.random.default_rng(seed)
    sem = FactorGraphSemantics()
    words = sem.labels
    region_of: dict[int, int] = {}
    app_obs: list[tuple[int, str, dict[str, float]]] = []
    labels: dict[str, list[tuple[int, str, float]]] = {}
    next_region, next_node = 1, 0
    for step in range(int(rng.integers(5, 40))):
        regions = sorted(set(region_of.values()))
        op = rng.choice(["add", "add", "app", "app", "label", "retract", "split", "merge"])
        if op == "add" or not region_of:
            r = int(rng.choice(regions)) if regions and rng.random() < 0.7 else next_region
            next_region += r == next_region
            sem.add_node(next_node, r)
            region_of[next_node] = r
            next_node += 1
        elif op == "app":
            n = int(rng.integers(next_node))
            src = str(rng.choice(["laser", "camera"]))
            probs = dict(zip(CLASSES, rng.dirichlet(np.ones(3)).tolist()))
            sem.observe_appearance(n, src, probs)
            app_obs.append((n, src, probs))
        elif op == "label":
            n, key = int(rng.integers(next_node)), f"k{int(rng.integers(4))}"
            w, rho = str(rng.choice(words)), float(rng.uniform(0, 1))
            sem.observe_label(n, w, rho, key=key)
            labels.setdefault(key, []).append((n, w, rho))
        elif op == "retract" and labels:
            key = str(rng.choice(sorted(labels)))
            sem.retract(key)
            del labels[key]
        elif op == "split":
            r = int(rng.choice(regions))
            members = [n for n, q in region_of.items() if q == r]
            if len(members) < 2:
                continue
            k = int(rng.integers(1, len(members)))
            moved = [int(x) for x in rng.choice(members, size=k, replace=False)]
            sem.split(r, next_region, moved)
            for n in moved:
                region_of[n] = next_region
            next_region += 1
        elif op == "merge" and len(regions) >= 2:
            keep, absorb = (int(x) for x in rng.choice(regions, size=2, replace=False))
            sem.merge(keep, absorb)
            for n, q in region_of.items():
                if q == absorb:
                    region_of[n] = keep
    ref = FactorGraphSemantics()
    for n in sorted(region_of):
        ref.add_node(n, region_of[n])
    for n, src, probs in app_obs:
        ref.observe_appearance(n, src, probs)
    for key, obs in labels.items():
        for n, w, rho in obs:
            ref.observe_label(n, w, rho, key=key)
    for r in set(region_of.values()):
        np.testing.assert_allclose(sem.category_distribution(r), ref.category_distribution(r), atol=1e-9)
        np.testing.assert_allclose(sem.label_distribution(r), ref.label_distribution(r), atol=1e-9)
    for n in region_of:
        assert sem.region_of(n) == region_of[n]
        np.testing.assert_allclose(sem.appearance_distribution(n), ref.appearance_distribution(n), atol=1e-9)
