"""Built-in scene classifiers run by the mapper, and the semantic-layer factory (docs/semantic-layer.md).

The laser classifier runs once per node on the node's scan (particle-independent: the mapper computes it
once and gives the same output to every particle). The built-in laser model depends on the laser: one model per
trained field of view (:data:`LASER_MODELS`), the one nearest the scan's angular extent (:func:`laser_model_for`);
a configured model file is used for every scan. With ``semantics.laser_model_confusion`` each output goes to the
factor graph with the confusion table P(l | a) of the model that made it (:class:`LaserOutput`): a wider model's
own table, shipped beside it (:mod:`mapping.semantics.laser_confusion`), or ``None`` for the 180° model and a
configured file, whose table is the semantic model's ``confusion.laser``; without it (the default) every output
carries ``None``. The camera classifier, when a model is configured,
runs on each ``image`` event. Both enter the factor graph as *built-in* evidence, which the first
external ``appearance`` event of the same source replaces (:class:`FactorGraphSemantics`).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Literal

from mapping.config import SemanticsConfig
from mapping.errors import InputError
from mapping.events import ImageEvent
from mapping.filter.nodes import Node
from mapping.semantic_layer import SemanticLayer, UniformSemantics
from mapping.semantics.crfh import classify_image
from mapping.semantics.factor_graph import FactorGraphSemantics
from mapping.semantics.laser_confusion import load_laser_confusion, with_held_out_laser_confusion
from mapping.semantics.laser_features import model_features
from mapping.semantics.appearance_smoothing import smoothed_model
from mapping.semantics.model import SemanticModel, Table, default_semantic_model, load_semantic_model
from mapping.semantics.region_extent import load_region_extent_cue
from mapping.semantics.scene_classifier import LinearSceneClassifier, load_classifier

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class LaserModelFiles:
    """A shipped laser model and its confusion table (package paths); ``confusion=None``: the semantic model's
    ``confusion.laser`` is this model's table."""

    model: str
    confusion: str | None


#: The shipped laser models by the field of view (degrees) they were trained on (docs/models/laser-classifier.md):
#: 180° is the simulator's default laser (and the Radish logs' SICK), its table the semantic model's
#: ``confusion.laser``; the others are trained by ``semmap train-laser --fov N``, their own tables written by its
#: ``--confusion-out``. The one place of the model → table rule.
LASER_MODELS: dict[float, LaserModelFiles] = {
    180.0: LaserModelFiles("data/laser_classifier.json", None),
    270.0: LaserModelFiles("data/laser_classifier_fov270.json", "data/laser_confusion_fov270.json"),
    360.0: LaserModelFiles("data/laser_classifier_fov360.json", "data/laser_confusion_fov360.json"),
}


@dataclass(frozen=True)
class LaserModel:
    """A laser classifier with its P(l | a) (``None``: the semantic model's ``confusion.laser``)."""

    classifier: LinearSceneClassifier
    confusion: Table | None


@dataclass(frozen=True)
class LaserOutput:
    """P(appearance | scan) of one node's scan and the confusion table of the model that gave it."""

    probs: dict[str, float]
    confusion: Table | None


def scan_fov_deg(angle_increment: float, beams: int) -> float:
    """A scan's angular extent in degrees: first to last beam (181 beams 1° apart: 180°)."""
    return abs(math.degrees(angle_increment)) * max(beams - 1, 0)


def nearest_fov(fov_deg: float) -> float:
    """The field of view of :data:`LASER_MODELS` nearest ``fov_deg`` (a tie goes to the narrower)."""
    return min(LASER_MODELS, key=lambda f: (abs(f - fov_deg), f))


@lru_cache(maxsize=len(LASER_MODELS))
def builtin_laser_model(fov_deg: float) -> LaserModel:
    """The shipped laser model of field of view ``fov_deg`` (a key of :data:`LASER_MODELS`) with its table, each
    file parsed once; a table whose classes are not the classifier's is an error naming the file."""
    files = LASER_MODELS[fov_deg]
    data = resources.files("mapping")
    clf = LinearSceneClassifier.model_validate_json(data.joinpath(files.model).read_text())
    if files.confusion is None:
        return LaserModel(clf, None)
    where = f"mapping/{files.confusion}"
    table = load_laser_confusion(data.joinpath(files.confusion).read_text(), where)
    if table.classes != clf.classes:
        raise InputError(where, 0, "classes", f"{table.classes} are not the classes of {files.model} {clf.classes}")
    return LaserModel(clf, table.confusion)


def builtin_laser_classifier(fov_deg: float) -> LinearSceneClassifier:
    """The shipped laser classifier of field of view ``fov_deg`` (a key of :data:`LASER_MODELS`)."""
    return builtin_laser_model(fov_deg).classifier


def laser_model_for(fov_deg: float) -> LinearSceneClassifier:
    """The shipped laser classifier for a scan of angular extent ``fov_deg``: the nearest trained field of view."""
    return builtin_laser_classifier(nearest_fov(fov_deg))


def default_laser_classifier() -> LinearSceneClassifier:
    """The shipped 180° ``mapping/data/laser_classifier.json`` (model card: docs/models/laser-classifier.md)."""
    return builtin_laser_classifier(180.0)


@lru_cache(maxsize=1)
def default_camera_classifier() -> LinearSceneClassifier:
    """The shipped ``mapping/data/camera_classifier.json`` (model card: docs/models/camera-classifier.md)."""
    text = resources.files("mapping").joinpath("data/camera_classifier.json").read_text()
    return LinearSceneClassifier.model_validate_json(text)


def _classifier(name: str | None, builtin: Callable[[], LinearSceneClassifier]) -> LinearSceneClassifier | None:
    if name is None:
        return None
    return builtin() if name == "builtin" else load_classifier(name)


class SceneClassifiers:
    """The configured built-in laser / camera classifiers (either may be ``None``: off). ``laser="builtin"``: the
    shipped model per field of view, picked per scan (:func:`laser_model_for`); ``model_confusion``: its outputs
    carry the model's own table (:data:`LASER_MODELS`)."""

    def __init__(
        self, *, laser: LinearSceneClassifier | Literal["builtin"] | None, camera: LinearSceneClassifier | None,
        image_dir: str | None = None, model_confusion: bool = False,
    ) -> None:
        self.laser_model = laser
        self.camera_model = camera
        self.image_dir = Path(image_dir) if image_dir else None
        self.model_confusion = model_confusion

    @classmethod
    def from_config(cls, cfg: SemanticsConfig) -> SceneClassifiers:
        laser = cfg.laser_classifier
        return cls(laser="builtin" if laser == "builtin" else None if laser is None else load_classifier(laser),
                   camera=_classifier(cfg.camera_classifier, default_camera_classifier), image_dir=cfg.image_dir,
                   model_confusion=cfg.laser_model_confusion)

    def laser(self, node: Node) -> LaserOutput | None:
        """P(appearance | the node's scan) with its model's table, or ``None`` when no laser model is loaded."""
        if self.laser_model is None:
            return None
        scan = node.scan
        if self.laser_model == "builtin":
            chosen = builtin_laser_model(nearest_fov(scan_fov_deg(scan.angle_increment, scan.n_beams)))
        else:
            chosen = LaserModel(self.laser_model, None)
        model = chosen.classifier
        feats = model_features(scan.ranges, scan.angles(), range_max=scan.range_max, names=model.feature_names)
        return LaserOutput(model.probs_dict(feats), chosen.confusion if self.model_confusion else None)

    def image_path(self, event: ImageEvent) -> Path | None:
        """The file an image event names: in ``image_dir`` (the server's blobs) when set, else beside the log."""
        rel = Path(event.file)
        candidates = [rel] if rel.is_absolute() else []
        if self.image_dir is not None and not rel.is_absolute() and ".." not in rel.parts:
            candidates.append(self.image_dir / rel)
        if not rel.is_absolute() and event.where:
            candidates.append(Path(event.where.rsplit(":", 1)[0]).parent / rel)
        return next((p for p in candidates if p.is_file()), None)

    def camera(self, event: ImageEvent) -> dict[str, float] | None:
        """P(appearance | image) for an image event, or ``None`` (no model, no such file, a frame that does not
        decode: logged, the frame skipped)."""
        if self.camera_model is None:
            return None
        path = self.image_path(event)
        if path is None:
            log.warning("%s: file: image %s not found: not classified", event.where or "image", event.file)
            return None
        try:
            return classify_image(self.camera_model, path)
        except InputError as err:
            log.warning("%s: file: %s: not classified", event.where or "image", err.reason)
            return None


def observe_builtin(layer: SemanticLayer, node: int, source: str, probs: dict[str, float],
                    confusion: Table | None = None) -> None:
    """Give a built-in classifier's output to a layer that separates built-in from external evidence;
    ``confusion``: the classifier's own P(l | a) (``None``: the layer's table of ``source``)."""
    method = layer.observe_builtin
    if method is not None:
        method(node, source, probs, confusion=confusion)


def wants_builtin(layer: SemanticLayer, source: str) -> bool:
    """False once the layer has external evidence of ``source`` (then running the classifier is wasted)."""
    check = layer.uses_builtin
    return bool(check(source)) if check is not None else False


def semantic_layer_factory(cfg: SemanticsConfig, model: SemanticModel | None = None):  # type: ignore[no-untyped-def]
    """A zero-argument factory of the configured layer (one call per particle): the one place a layer is built from
    ``semantics.*``, every option carried through. ``model`` replaces the configured one (``cfg.model`` and
    ``cfg.category_prior``: a benchmark's own tables, its prior as given); ``appearance_smoothing`` still applies.
    The model is built once, so every particle shares one model object (label growth is memoised per model, and
    layers compare their model by identity)."""
    if cfg.layer == "uniform":
        return UniformSemantics
    if model is None:
        model = load_semantic_model(cfg.model) if cfg.model else default_semantic_model()
        model = model.with_fitted_prior() if cfg.category_prior == "fitted" else model
    if cfg.appearance_smoothing:  # ε = 0 keeps the model object itself
        model = smoothed_model(model, cfg.appearance_smoothing)
    if cfg.laser_confusion_held_out:
        model = with_held_out_laser_confusion(model)
    tau, outliers, ratio = cfg.appearance_correlation, cfg.appearance_outliers, cfg.labelled_appearance_ratio
    cue = None if cfg.region_extent_cue is None else load_region_extent_cue(cfg.region_extent_cue)
    cue_ratio, heard = cfg.region_extent_max_ratio, cfg.region_extent_label_ratio
    rho, length = cfg.appearance_region_correlation, cfg.appearance_correlation_length
    return lambda: FactorGraphSemantics(model, appearance_correlation=tau, appearance_outliers=outliers,
                                        labelled_appearance_ratio=ratio, region_extent_cue=cue,
                                        region_extent_max_ratio=cue_ratio, region_extent_label_ratio=heard,
                                        appearance_region_correlation=rho, appearance_correlation_length=length,
                                        labelled_hallway_looks=cfg.labelled_hallway_looks,
                                        unheard_category_prior=cfg.unheard_category_prior)
