"""Train the laser scene classifier and measure it on ipa test maps of buildings not used in training.

``semmap train-laser`` calls :func:`train_laser`; the held-out confusion matrix it reports (rows = true
class, normalised) is the P(l | a) table of the semantic model's ``confusion.laser`` (the 180° model's). The
report also gives the confusion on :data:`~mapping.semantics.laser_data.TABLE_MAPS` only (the held-out maps no
varied-test-bed tour scores): :func:`laser_confusion` makes it the model's own table, shipped beside a model of
another field of view (:mod:`mapping.semantics.laser_confusion`).

Training data: simulated scans of the ipa training maps, the same-building ipa test maps and generated floors;
optionally also of the same-building maps with their furniture drawn (``furniture``), roughened by a
:class:`~mapping.semantics.laser_data.ScanAugmentation` (``augment``), and real scans of registered Radish logs
(``real``, :mod:`mapping.semantics.laser_real`). The held-out maps of a building with a real training log are
dropped from the held-out test.

:func:`measure_laser` gives the same held-out report of a model already trained (``semmap train-laser
--measure MODEL``): the shipped wider models' tables are measured so, on the ipa plans as the simulator draws them
today.

``fov_deg`` trains a model for another laser: the simulator's laser with that field of view and one beam per
degree (``fov_deg + 1`` beams, the 1° spacing of the default 181 over 180°); everything else (maps, poses, labels,
held-out maps) is the same, so each field of view's model sees the same buildings.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
from pydantic import BaseModel

from mapping.config import SimulationConfig
from mapping.semantics.laser_data import (
    CLASSES,
    HELD_OUT_MAPS,
    SAME_BUILDING_MAPS,
    TABLE_MAPS,
    VORONOI_TRAINING,
    LabelledMap,
    ScanAugmentation,
    from_floor,
    furnished,
    from_voronoi_training,
    sample_scans,
)
from mapping.semantics.laser_confusion import LaserConfusion, confusion_from_counts
from mapping.semantics.laser_features import FEATURE_NAMES, batch_features, select_features
from mapping.semantics.laser_real import RealLogTruth, real_labelled_scans
from mapping.semantics.scene_classifier import LinearSceneClassifier, confusion_matrix, fit_linear_classifier
from mapping.simulation.generated_floor import generated_floor
from mapping.simulation.ipa_floor import ipa_floor


class LaserReport(BaseModel):
    """Held-out accuracy: three classes, room-vs-hallway (room ∪ open_area against hallway), per map."""

    classes: list[str]
    train_scans: int
    test_scans: int
    accuracy: float
    room_vs_hallway_accuracy: float
    confusion_counts: list[list[int]]
    confusion: list[list[float]]
    per_map_accuracy: dict[str, float]
    train_maps: list[str]
    test_maps: list[str]
    table_maps: list[str] = []
    table_confusion_counts: list[list[int]] = []


def laser_confusion(report: LaserReport, command: str) -> LaserConfusion:
    """The model's own confusion table: its confusion on the report's ``table_maps`` (:data:`TABLE_MAPS`)."""
    counts = report.table_confusion_counts
    return LaserConfusion(classes=report.classes, confusion=confusion_from_counts(counts, report.classes),
                          test_maps=report.table_maps, test_scans=sum(map(sum, counts)), confusion_counts=counts,
                          command=command)


def labelled_scans(
    maps: list[LabelledMap], *, per_map: int, config: SimulationConfig, rng: np.random.Generator,
    augment: ScanAugmentation | None = None, filled: bool = False,
) -> tuple[np.ndarray, list[str], list[str]]:
    """Features (N, F), class names and map names of ``per_map`` scans from every map (``filled``: F =
    :data:`~mapping.semantics.laser_features.ALL_NAMES`, else the plain features)."""
    feats, labels, names = [], [], []
    for m in maps:
        r, angles, lab = sample_scans(m, count=per_map, config=config, rng=rng, augment=augment)
        feats.append(batch_features(r, angles, range_max=config.range_max, filled=filled))
        labels += lab
        names += [m.name] * len(lab)
    return np.vstack(feats), labels, names


def training_maps(data_dir: Path, *, generated_seeds: range, furniture: bool = False) -> list[LabelledMap]:
    """The simulated training maps; with ``furniture`` also each same-building map with its furniture."""
    folder = data_dir / "ipa_room_segmentation" / "training_maps" / "voronoi_random_field"
    maps = [from_voronoi_training(folder / f) for f in VORONOI_TRAINING]
    floors = [ipa_floor(n, data_dir=data_dir) for n in SAME_BUILDING_MAPS]
    maps += [from_floor(f) for f in floors]
    if furniture:
        test_maps = data_dir / "ipa_room_segmentation" / "test_maps"
        maps += [furnished(f, test_maps / f"{f.name}_furnitures.png") for f in floors]
    maps += [from_floor(generated_floor(seed=s)) for s in generated_seeds]
    return maps


#: Generated floors whose corridors are halls as wide as an open area (:func:`wide_hall_maps`): seeds and width
#: range (m). freiburg-101's hallway is a hall ~8.8 m wide (shortest beam left + right), the other training
#: hallways ~3.2 m; a model that never saw such a hall calls it an open area.
WIDE_HALL_SEEDS: range = range(300, 306)
WIDE_HALL_WIDTH: tuple[float, float] = (6.0, 10.0)


def wide_hall_maps(seeds: range = WIDE_HALL_SEEDS, width: tuple[float, float] = WIDE_HALL_WIDTH) -> list[LabelledMap]:
    """Generated office floors with ``width``-wide halls for corridors (``generated-wide-<seed>``)."""
    return [from_floor(generated_floor(seed=s, hall_width=width)) for s in seeds]


def furnished_held_out(data_dir: Path, names: tuple[str, ...] = HELD_OUT_MAPS) -> list[LabelledMap]:
    """The held-out ipa maps with their furniture drawn."""
    test_maps = data_dir / "ipa_room_segmentation" / "test_maps"
    return [furnished(ipa_floor(n, data_dir=data_dir), test_maps / f"{n}_furnitures.png") for n in names]


def room_vs_hallway(truth: list[str], pred: list[str]) -> float:
    return float(np.mean([(t == "hallway") == (p == "hallway") for t, p in zip(truth, pred)]))


def evaluate(clf: LinearSceneClassifier, x: np.ndarray, y: list[str], names: list[str]) -> LaserReport:
    pred = clf.predict(x)
    counts = confusion_matrix(y, pred, list(CLASSES))
    rows = counts / np.maximum(counts.sum(axis=1, keepdims=True), 1.0)
    per_map = {n: float(np.mean([t == p for t, p, m in zip(y, pred, names) if m == n])) for n in dict.fromkeys(names)}
    on_table = [i for i, m in enumerate(names) if m in TABLE_MAPS]
    table_counts = confusion_matrix([y[i] for i in on_table], [pred[i] for i in on_table], list(CLASSES))
    return LaserReport(
        classes=list(CLASSES), train_scans=0, test_scans=len(y),
        accuracy=float(np.mean([t == p for t, p in zip(y, pred)])),
        room_vs_hallway_accuracy=room_vs_hallway(y, pred),
        confusion_counts=counts.astype(int).tolist(), confusion=rows.round(4).tolist(),
        per_map_accuracy=per_map, train_maps=[], test_maps=list(dict.fromkeys(names)),
        table_maps=[m for m in dict.fromkeys(names) if m in TABLE_MAPS],
        table_confusion_counts=table_counts.astype(int).tolist(),
    )


def fov_laser(config: SimulationConfig, fov_deg: float) -> SimulationConfig:
    """``config``'s laser with field of view ``fov_deg`` and one beam per degree (``fov_deg + 1`` beams)."""
    return config.model_copy(update={"fov_deg": float(fov_deg), "beams": int(round(fov_deg)) + 1})


def train_laser(
    data_dir: Path,
    *,
    per_map: int = 300,
    generated_seeds: range = range(100, 106),
    seed: int = 0,
    config: SimulationConfig | None = None,
    l2: float = 1e-3,
    furniture: bool = False,
    augment: ScanAugmentation | None = None,
    real: list[RealLogTruth] | None = None,
    command: str | None = None,
    fov_deg: float | None = None,
) -> tuple[LinearSceneClassifier, LaserReport]:
    """Fit on training maps + same-building ipa maps + generated floors (+ furnished copies, augmented scans,
    real logs); test on :data:`HELD_OUT_MAPS` without the buildings of ``real``. ``fov_deg``: the laser of
    :func:`fov_laser` instead of ``config``'s."""
    cfg = config or SimulationConfig()
    if fov_deg is not None:
        cfg = fov_laser(cfg, fov_deg)
    rng = np.random.default_rng(seed)
    train = training_maps(data_dir, generated_seeds=generated_seeds, furniture=furniture)
    x, y, _ = labelled_scans(train, per_map=per_map, config=cfg, rng=rng)
    trained_on = [m.name for m in train]
    if augment is not None:
        xa, ya, _ = labelled_scans(train, per_map=per_map, config=cfg, rng=rng, augment=augment)
        x, y = np.vstack([x, xa]), y + ya
    for t in real or []:
        xr, yr, _ = real_labelled_scans(data_dir, t)
        x, y = np.vstack([x, xr]), y + yr
        trained_on.append(f"{t.log} (real, plan {t.plan})")
    meta = {
        "trained_on": trained_on, "scans_per_map": per_map, "seed": seed,
        "laser": {"beams": cfg.beams, "fov_deg": cfg.fov_deg, "range_max": cfg.range_max,
                  "range_noise_std": cfg.range_noise_std, "dropout_rate": cfg.dropout_rate},
        "augment": None if augment is None else dataclasses.asdict(augment),
        "command": command or f"semmap train-laser --data {data_dir} --scans {per_map} --seed {seed}",
    }
    clf = fit_linear_classifier(x, y, kind="laser", classes=list(CLASSES), feature_names=list(FEATURE_NAMES),
                                l2=l2, meta=meta)
    report = held_out_report(clf, data_dir, per_map=per_map, config=cfg, rng=rng,
                             skip={t.plan for t in real or []})
    return clf, report.model_copy(update={"train_scans": len(y), "train_maps": [m.name for m in train]})


def held_out_report(
    clf: LinearSceneClassifier, data_dir: Path, *, per_map: int, config: SimulationConfig, rng: np.random.Generator,
    skip: set[str] | frozenset[str] = frozenset(),
) -> LaserReport:
    """``clf`` on ``per_map`` scans of every :data:`HELD_OUT_MAPS` map not in ``skip``, with ``config``'s laser."""
    test = [from_floor(ipa_floor(n, data_dir=data_dir)) for n in HELD_OUT_MAPS if n not in skip]
    xt, yt, nt = labelled_scans(test, per_map=per_map, config=config, rng=rng)
    return evaluate(clf, select_features(xt, clf.feature_names), yt, nt)


def measure_laser(
    clf: LinearSceneClassifier, data_dir: Path, *, per_map: int = 300, seed: int = 0, fov_deg: float | None = None,
) -> LaserReport:
    """A trained model's held-out report (no training): scans of :func:`fov_laser`'s laser (the default one when
    ``fov_deg`` is ``None``) drawn with ``seed``."""
    cfg = SimulationConfig() if fov_deg is None else fov_laser(SimulationConfig(), fov_deg)
    report = held_out_report(clf, data_dir, per_map=per_map, config=cfg, rng=np.random.default_rng(seed))
    return report.model_copy(update={"train_maps": list(clf.meta.get("trained_on", []))})
