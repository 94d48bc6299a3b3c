"""FactorGraphSemantics: BP marginals against brute-force enumeration, and the layer's bookkeeping."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.semantics import FactorGraphSemantics, default_semantic_model, parse_semantic_model


def small_model(**over):  # 3 categories, 5 labels, 2 appearance classes
    data = {
        "categories": {"hallway": ["hall", "corridor"], "office": ["office"], "lab": ["lab", "workshop"]},
        "appearance_classes": ["room", "hallway"],
        "category_appearance": {
            "hallway": {"room": 0.1, "hallway": 0.9},
            "office": {"room": 0.8, "hallway": 0.2},
            "lab": {"room": 0.6, "hallway": 0.4},
        },
        "confusion": {
            "laser": {"room": {"room": 0.85, "hallway": 0.15}, "hallway": {"room": 0.25, "hallway": 0.75}},
            "camera": {"room": {"room": 0.7, "hallway": 0.3}, "hallway": {"room": 0.3, "hallway": 0.7}},
        },
        "category_prior": {"hallway": 0.3, "office": 0.5, "lab": 0.2},
    }
    data.update(over)
    return parse_semantic_model(data)


def brute_force(model, node_obs, label_obs, tau=None, outliers="category", place_obs=()):
    """Enumerate C, Λ, every a_n, every l (one per classifier output) and every Φ_k; return (P(C), P(Λ)).

    With ``tau`` (appearance correlation) also the region appearance A_r ~ P(A | C) and per node a switch
    z_n ~ Bernoulli(τ): z_n = 1 → a_n = A_r, z_n = 0 → a_n ~ P(a | C) (the generative model, enumerated).
    ``place_obs`` (word, ρ, node): a label about node's place, informative only when z_node = 1."""
    k, nl, na = len(model.category_names), len(model.label_names), len(model.appearance_classes)
    shape = [k, nl] + [na] * len(node_obs)
    obs_vars = [(i, src, q) for i, obs in enumerate(node_obs) for src, q in obs]
    label_obs = list(label_obs) + [(w, r) for w, r, _ in place_obs]
    shape += [na] * len(obs_vars) + [2] * len(label_obs)
    if tau is not None:
        shape += [na] + [2] * len(node_obs)
    nd = len(shape)
    joint = np.ones(shape)

    def factor(axes, table):
        idx = [1] * nd
        for ax, s in zip(axes, table.shape):
            idx[ax] = s
        order = np.argsort(axes)
        t = np.transpose(table, order) if len(axes) > 1 else table
        return t.reshape([shape[a] if a in axes else 1 for a in range(nd)])

    nonlocal_joint = [joint]
    nonlocal_joint[0] = joint * factor([0], model.prior) * factor([0, 1], model.label_table)
    ax_region = 2 + len(node_obs) + len(obs_vars) + len(label_obs)
    if tau is None:
        for i in range(len(node_obs)):
            nonlocal_joint[0] = nonlocal_joint[0] * factor([0, 2 + i], model.appearance_table)
    else:
        nonlocal_joint[0] = nonlocal_joint[0] * factor([0, ax_region], model.appearance_table)
        # (C, A_r, z, a): z = 0 → τ0 · P(a | C); z = 1 → τ · [a = A_r]
        node_f = np.zeros((k, na, 2, na))
        out = model.appearance_table if outliers == "category" else np.tile(model.prior @ model.appearance_table, (k, 1))
        node_f[:, :, 0, :] = (1.0 - tau) * out[:, None, :]
        node_f[:, :, 1, :] = tau * np.eye(na)[None, :, :]
        for i in range(len(node_obs)):
            nonlocal_joint[0] = nonlocal_joint[0] * factor([0, ax_region, ax_region + 1 + i, 2 + i], node_f)
    base = 2 + len(node_obs)
    for j, (i, src, q) in enumerate(obs_vars):
        conf = model.confusion_table(src)  # P(l | a)
        nonlocal_joint[0] = nonlocal_joint[0] * factor([2 + i, base + j], conf) * factor([base + j], np.asarray(q))
    base += len(obs_vars)
    for j, (word, rho) in enumerate(label_obs):
        w = model.label_index(word)
        # Φ=1: P(w | Λ) co-occurrence; Φ=0: uniform 1/L; P(Φ).
        lik = np.stack([np.full(nl, 1.0 / nl), model.cooccurrence[:, w]], axis=1)  # (L, 2)
        place = j - (len(label_obs) - len(place_obs))
        if place >= 0:  # z_n = 0: the word is about another place, uniform whatever Φ
            z_ax = ax_region + 1 + place_obs[place][2]
            lik = np.stack([np.full((nl, 2), 1.0 / nl), lik], axis=2)  # (L, Φ, z)
            nonlocal_joint[0] = nonlocal_joint[0] * factor([1, base + j, z_ax], lik)
        else:
            nonlocal_joint[0] = nonlocal_joint[0] * factor([1, base + j], lik)
        nonlocal_joint[0] = nonlocal_joint[0] * factor([base + j], np.array([1 - rho, rho]))
    j = nonlocal_joint[0]
    pc = j.sum(axis=tuple(range(1, nd)))
    pl = j.sum(axis=tuple([0] + list(range(2, nd))))
    pa = [j.sum(axis=tuple(a for a in range(nd) if a != 2 + i)) for i in range(len(node_obs))]
    return pc / pc.sum(), pl / pl.sum(), [p / p.sum() for p in pa]


def _fed(sem, model, node_obs, label_obs, rng):  # type: ignore[no-untyped-def]
    """``sem`` with the nodes (all in region 0), their appearance outputs and the label observations, each
    label on a node drawn from ``rng``."""
    for i, obs in enumerate(node_obs):
        sem.add_node(i, 0)
        for src, q in obs:
            sem.observe_appearance(i, src, dict(zip(model.appearance_classes, q.tolist())))
    for j, (word, rho) in enumerate(label_obs):
        sem.observe_label(int(rng.integers(len(node_obs))), word, rho, key=f"u{j}")
    return sem


@pytest.mark.parametrize("seed", range(6))
def test_bp_marginals_equal_brute_force(seed):
    rng = np.random.default_rng(seed)
    model = small_model()
    n_nodes = int(rng.integers(1, 4))
    node_obs = []
    for _ in range(n_nodes):
        obs = []
        for src in rng.choice(["laser", "camera"], size=int(rng.integers(0, 3))):
            obs.append((str(src), rng.dirichlet(np.ones(2))))
        node_obs.append(obs)
    words = ["hall", "corridor", "office", "lab", "workshop"]
    label_obs = [(str(rng.choice(words)), float(rng.uniform(0.1, 0.95))) for _ in range(int(rng.integers(0, 3)))]
    sem = _fed(FactorGraphSemantics(model), model, node_obs, label_obs, rng)
    pc, pl, pa = brute_force(model, node_obs, label_obs)
    np.testing.assert_allclose(sem.category_distribution(0), pc, atol=1e-12)
    np.testing.assert_allclose(sem.label_distribution(0), pl, atol=1e-12)
    for i in range(n_nodes):
        np.testing.assert_allclose(sem.appearance_distribution(i), pa[i], atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("tau", [0.0, 0.4, 0.9, 1.0])
@pytest.mark.parametrize("outliers", ["category", "marginal"])
def test_correlated_appearance_equals_brute_force(seed, tau, outliers):
    rng = np.random.default_rng(100 + seed)
    model = small_model()
    n_nodes = int(rng.integers(1, 4))
    node_obs = [[(str(src), rng.dirichlet(np.ones(2))) for src in rng.choice(["laser", "camera"], size=int(rng.integers(0, 3)))]
                for _ in range(n_nodes)]
    words = ["hall", "corridor", "office", "lab", "workshop"]
    label_obs = [(str(rng.choice(words)), float(rng.uniform(0.1, 0.95))) for _ in range(int(rng.integers(0, 3)))]
    sem = _fed(FactorGraphSemantics(model, appearance_correlation=tau, appearance_outliers=outliers), model, node_obs,
               label_obs, rng)
    pc, pl, pa = brute_force(model, node_obs, label_obs, tau=tau, outliers=outliers)
    np.testing.assert_allclose(sem.category_distribution(0), pc, atol=1e-12)
    np.testing.assert_allclose(sem.label_distribution(0), pl, atol=1e-12)
    for i in range(n_nodes):
        np.testing.assert_allclose(sem.appearance_distribution(i), pa[i], atol=1e-12)


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("tau", [0.0, 0.6, 0.94, 1.0])
def test_place_labels_equal_brute_force(seed, tau):
    """Egocentric labels coupled to their node's switch z_n, with region labels beside them; then a retraction."""
    rng = np.random.default_rng(300 + seed)
    model = small_model()
    n_nodes = int(rng.integers(1, 4))
    node_obs = [[(str(src), rng.dirichlet(np.ones(2))) for src in rng.choice(["laser", "camera"], size=int(rng.integers(0, 3)))]
                for _ in range(n_nodes)]
    words = ["hall", "corridor", "office", "lab", "workshop"]
    label_obs = [(str(rng.choice(words)), float(rng.uniform(0.1, 0.95))) for _ in range(int(rng.integers(0, 2)))]
    place_obs = [(str(rng.choice(words)), float(rng.uniform(0.1, 0.95)), int(rng.integers(n_nodes)))
                 for _ in range(int(rng.integers(1, 3)))]
    sem = _fed(FactorGraphSemantics(model, appearance_correlation=tau, appearance_outliers="marginal"), model, node_obs,
               label_obs, rng)
    for j, (word, rho, node) in enumerate(place_obs):
        sem.observe_place_label(node, word, rho, key=f"p{j}")
    pc, pl, pa = brute_force(model, node_obs, label_obs, tau=tau, outliers="marginal", place_obs=place_obs)
    np.testing.assert_allclose(sem.category_distribution(0), pc, atol=1e-10)
    np.testing.assert_allclose(sem.label_distribution(0), pl, atol=1e-10)
    for i in range(n_nodes):
        np.testing.assert_allclose(sem.appearance_distribution(i), pa[i], atol=1e-10)
    sem.retract("p0")
    pc, pl, pa = brute_force(model, node_obs, label_obs, tau=tau, outliers="marginal", place_obs=place_obs[1:])
    np.testing.assert_allclose(sem.category_distribution(0), pc, atol=1e-10)
    np.testing.assert_allclose(sem.label_distribution(0), pl, atol=1e-10)


def test_place_label_at_an_outlier_node_moves_a_corridor_region_less():
    """A lab named while its node sits in a long corridor's region: that node (laser and camera: open area) does
    not look like the corridor, so the label is likely about another place (z_n = 0) and moves the corridor's
    category less than the same label as a region label does."""
    model = default_semantic_model()
    hall = model.category_names.index("hallway")
    out = {}
    for how in ("none", "region", "place"):
        sem = FactorGraphSemantics(model, appearance_correlation=0.94, appearance_outliers="marginal")
        for i in range(30):
            sem.add_node(i, 0)
            sem.observe_appearance(i, "laser", {"hallway": 0.9, "room": 0.05, "open_area": 0.05})
        sem.add_node(30, 0)
        for src in ("laser", "camera"):
            sem.observe_appearance(30, src, {"open_area": 0.95, "room": 0.03, "hallway": 0.02})
        if how == "region":
            sem.observe_label(30, "lab", 0.8, key="u")
        elif how == "place":
            sem.observe_place_label(30, "lab", 0.8, key="u")
        out[how] = sem.category_distribution(0)[hall]
    assert out["none"] - out["place"] < 0.5 * (out["none"] - out["region"])


def test_place_label_follows_its_node_when_the_room_splits_off():
    model = default_semantic_model()
    lab = model.label_names.index("lab")
    sem = FactorGraphSemantics(model, appearance_correlation=0.94, appearance_outliers="marginal")
    for i in range(10):
        sem.add_node(i, 0)
        sem.observe_appearance(i, "laser", {"hallway": 0.9, "room": 0.05, "open_area": 0.05})
    for i in range(10, 14):
        sem.add_node(i, 0)
        sem.observe_appearance(i, "laser", {"open_area": 0.95, "room": 0.03, "hallway": 0.02})
    sem.observe_place_label(12, "lab", 0.8, key="u")
    inside = sem.label_distribution(0)[lab]
    sem.split(0, 1, [10, 11, 12, 13])
    own = sem.label_distribution(1)
    assert int(np.argmax(own)) == lab and own[lab] > 2 * inside  # in its own room's region the label decides it
    sem.merge(0, 1)
    np.testing.assert_allclose(sem.label_distribution(0)[lab], inside, atol=1e-12)


def test_correlated_appearance_saturates_while_independent_grows():
    """Many room-looking nodes: independent a_n multiply P(room | C) per node, a shared A_r counts it once."""
    model = default_semantic_model()
    office, lounge = model.category_names.index("office"), model.category_names.index("lounge")
    ratio = {}
    for tau in (0.0, 1.0):
        sem = FactorGraphSemantics(model, appearance_correlation=tau)
        for n in range(30):
            sem.add_node(n, 0)
            sem.observe_appearance(n, "laser", {"room": 0.9, "hallway": 0.05, "open_area": 0.05})
        cat = sem.category_distribution(0)
        ratio[tau] = cat[office] / cat[lounge]
    app = model.appearance_table
    # fully correlated: at most P(room | office) / P(room | lounge) (A_r certain), far below the independent power
    assert ratio[1.0] <= app[office, 0] / app[lounge, 0] * (1 + 1e-9)
    assert ratio[0.0] > 100 * ratio[1.0]


def test_marginal_outliers_bound_the_appearance_evidence_at_any_tau_below_one():
    """Outlier nodes drawn independently of C carry no category evidence: office/lounge stays below the
    one-region bound P(room | office) / P(room | lounge) however many nodes, also with τ < 1."""
    model = default_semantic_model()
    office, lounge = model.category_names.index("office"), model.category_names.index("lounge")
    bound = model.appearance_table[office, 0] / model.appearance_table[lounge, 0]
    for n in (5, 50):
        sem = FactorGraphSemantics(model, appearance_correlation=0.7, appearance_outliers="marginal")
        for i in range(n):
            sem.add_node(i, 0)
            sem.observe_appearance(i, "laser", {"room": 0.9, "hallway": 0.05, "open_area": 0.05})
        cat = sem.category_distribution(0)
        assert 1.0 < cat[office] / cat[lounge] <= bound * (1 + 1e-9)


def test_hallway_looking_region_ends_hallway():
    sem = FactorGraphSemantics()
    rng = np.random.default_rng(1)
    for n in range(8):
        sem.add_node(n, 0)
        p = rng.uniform(0.55, 0.9)
        sem.observe_appearance(n, "laser", {"hallway": p, "room": (1 - p) / 2, "open_area": (1 - p) / 2})
    cat = sem.category_distribution(0)
    assert sem.categories[int(np.argmax(cat))] == "hallway"
    assert cat[sem.categories.index("hallway")] > 0.9
    app = sem.appearance_distribution(3)
    assert sem.appearance_classes[int(np.argmax(app))] == "hallway"


def _room(sem, nodes, region, cls):
    for n in nodes:
        sem.add_node(n, region)
        sem.observe_appearance(n, "laser", {c: (0.8 if c == cls else 0.1) for c in sem.appearance_classes})


def test_split_recomputes_each_side_from_its_own_observations():
    sem = FactorGraphSemantics()
    _room(sem, range(0, 5), 0, "hallway")
    _room(sem, range(5, 10), 0, "room")
    sem.observe_label(7, "office", 0.8, key="u1")
    sem.split(0, 1, list(range(0, 5)))
    # Reference: the same observations fed to fresh regions.
    ref = FactorGraphSemantics()
    _room(ref, range(0, 5), 1, "hallway")
    _room(ref, range(5, 10), 0, "room")
    ref.observe_label(7, "office", 0.8, key="u1")
    for r in (0, 1):
        np.testing.assert_allclose(sem.category_distribution(r), ref.category_distribution(r), atol=1e-12)
        np.testing.assert_allclose(sem.label_distribution(r), ref.label_distribution(r), atol=1e-12)
    assert sem.categories[int(np.argmax(sem.category_distribution(1)))] == "hallway"
    assert sem.categories[int(np.argmax(sem.category_distribution(0)))] == "office"


def test_merge_combines_both_regions_evidence():
    sem = FactorGraphSemantics()
    _room(sem, range(0, 3), 0, "room")
    _room(sem, range(3, 6), 1, "room")
    sem.observe_label(4, "lab", 0.8, key="u")
    sem.merge(0, 1)
    ref = FactorGraphSemantics()
    _room(ref, range(0, 6), 0, "room")
    ref.observe_label(4, "lab", 0.8, key="u")
    np.testing.assert_allclose(sem.category_distribution(0), ref.category_distribution(0), atol=1e-12)
    np.testing.assert_allclose(sem.label_distribution(0), ref.label_distribution(0), atol=1e-12)


def test_label_observation_raises_that_region_only_and_retract_restores():
    sem = FactorGraphSemantics()
    _room(sem, range(0, 4), 0, "room")
    _room(sem, range(4, 8), 1, "room")
    i = sem.labels.index("kitchen")
    before = [sem.label_distribution(r) for r in (0, 1)]
    cat_before = sem.category_distribution(1)
    sem.observe_label(5, "kitchen", 0.8, key="utt-3")
    after = [sem.label_distribution(r) for r in (0, 1)]
    assert after[1][i] > 5 * before[1][i]
    np.testing.assert_array_equal(after[0], before[0])
    lounge = sem.categories.index("lounge")
    assert sem.category_distribution(1)[lounge] > cat_before[lounge]
    sem.retract("utt-3")
    np.testing.assert_array_equal(sem.label_distribution(1), before[1])
    np.testing.assert_array_equal(sem.category_distribution(1), cat_before)
    # With another label kept, retracting one restores to round-off.
    sem.observe_label(6, "office", 0.6, key="a")
    kept = sem.label_distribution(1)
    sem.observe_label(5, "kitchen", 0.8, key="b")
    sem.retract("b")
    np.testing.assert_allclose(sem.label_distribution(1), kept, atol=1e-14)


def test_synonyms_and_unknown_words():
    sem = FactorGraphSemantics()
    sem.add_node(0, 0)
    sem.observe_label(0, "Kitchenette", 0.9, key="k")  # synonym of kitchen
    lab = sem.label_distribution(0)
    assert sem.labels[int(np.argmax(lab))] == "kitchen"
    before = sem.label_distribution(0)
    sem.observe_label(0, "spaceship bridge", 0.9, key="x")
    np.testing.assert_array_equal(sem.label_distribution(0), before)
    with pytest.raises(ValueError, match="correspondence"):
        sem.observe_label(0, "office", 1.5, key="y")


def test_copy_is_independent():
    sem = FactorGraphSemantics()
    _room(sem, range(0, 4), 0, "room")
    twin = sem.copy()
    cat = sem.category_distribution(0)
    _room(twin, range(4, 8), 0, "hallway")
    twin.observe_label(1, "corridor", 0.9, key="c")
    twin.split(0, 1, [0, 1])
    np.testing.assert_array_equal(sem.category_distribution(0), cat)
    assert sem.region_of(0) == 0 and twin.region_of(0) == 1
    sem.observe_appearance(2, "camera", {"room": 0.9, "hallway": 0.05, "open_area": 0.05})
    assert not np.allclose(sem.category_distribution(0), cat)
    assert twin.region_of(5) == 0 and sem.region_of(5) is None


def test_external_source_replaces_builtin_evidence():
    sem = FactorGraphSemantics()
    ref = FactorGraphSemantics()
    for n in range(4):
        sem.add_node(n, 0)
        ref.add_node(n, 0)
        sem.observe_builtin(n, "laser", {"hallway": 0.9, "room": 0.05, "open_area": 0.05})
    sem.observe_builtin(0, "camera", {"room": 0.9, "hallway": 0.05, "open_area": 0.05})
    ref.observe_builtin(0, "camera", {"room": 0.9, "hallway": 0.05, "open_area": 0.05})
    ext = {"room": 0.7, "hallway": 0.2, "open_area": 0.1}
    sem.observe_appearance(3, "laser", ext)
    ref.observe_appearance(3, "laser", ext)
    sem.observe_builtin(2, "laser", {"hallway": 0.9, "room": 0.05, "open_area": 0.05})  # ignored now
    np.testing.assert_allclose(sem.category_distribution(0), ref.category_distribution(0), atol=1e-12)
    assert not sem.uses_builtin("laser") and sem.uses_builtin("camera")


def test_default_model_distributions_are_normalised():
    sem = FactorGraphSemantics(default_semantic_model())
    sem.add_node(0, 4)
    for d in (sem.category_distribution(4), sem.label_distribution(4)):
        assert d.min() > 0 and abs(d.sum() - 1) < 1e-12
    assert len(sem.category_distribution(4)) == 6
