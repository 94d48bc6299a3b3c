"""Localisation in the community map: a new frame's community from its nearest route descriptors.

Beyond the paper's text (which names localisation as the goal but gives no procedure): the frame's
descriptor is scored against every route descriptor with the route's similarity; the ``k`` most
similar frames vote with their similarity, and the confidence is the winning community's vote share.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from mapping.config import UrbanConfig
from mapping.urban.classes import ClassTable
from mapping.urban.centroids import depth_from_disparity_png, depth_from_mm_png
from mapping.urban.descriptors import SlotFeatures, descriptors
from mapping.urban.features import labels_to_slots
from mapping.urban.route import Camera
from mapping.urban.similarity import pairwise, prepare


@dataclass(frozen=True)
class LocalisationIndex:
    names: list[str]
    descriptors: np.ndarray  # (N, d) raw D_v of the route
    membership: np.ndarray  # (N,)
    cfg: UrbanConfig
    classes: ClassTable

    @staticmethod
    def load(path: str | Path) -> LocalisationIndex:
        z = np.load(Path(path), allow_pickle=False)
        cls = json.loads(str(z["classes"]))
        return LocalisationIndex(
            [str(n) for n in z["names"]], z["descriptors"], z["membership"],
            UrbanConfig.model_validate_json(str(z["settings"])),
            ClassTable(tuple(cls["classes"]), int(cls["unlabelled"])),
        )  # fmt: skip


@dataclass(frozen=True)
class Localisation:
    community: int
    confidence: float
    nearest: str  # the most similar route frame
    similarity: float

    def record(self, frame: str) -> dict[str, object]:
        """The JSON line of ``semmap localise`` and the REST route (same rounding)."""
        return {"frame": frame, "community": self.community, "confidence": round(self.confidence, 4),
                "nearest": self.nearest, "similarity": round(self.similarity, 4)}  # fmt: skip


def localise_descriptors(index: LocalisationIndex, desc: np.ndarray, *, k: int = 10) -> list[Localisation]:
    """Community and confidence of each (M, d) raw descriptor by similarity-weighted kNN vote."""
    sim = index.cfg.similarity
    route = prepare(index.descriptors, sim)
    query = prepare(desc, sim)
    s = pairwise(query, route, sim)
    k = min(k, s.shape[1])
    out: list[Localisation] = []
    n_comm = int(index.membership.max()) + 1
    for row in s:
        top = np.argpartition(-row, k - 1)[:k]
        votes = np.bincount(index.membership[top], weights=row[top].astype(np.float64), minlength=n_comm)
        c = int(np.argmax(votes))
        best = int(top[np.argmax(row[top])])
        total = votes.sum()
        out.append(Localisation(c, float(votes[c] / total) if total > 0 else 0.0, index.names[best], float(row[best])))
    return out


class LocalisationInputError(ValueError):
    """A bad query image or field; the message starts with the field and the file it names."""


def localise_arrays(
    index: LocalisationIndex,
    labels: list[np.ndarray],
    *,
    names: list[str] | None = None,
    depth_names: list[str] | None = None,
    disparity: list[np.ndarray] | None = None,
    depth: list[np.ndarray] | None = None,
    camera: Camera | None = None,
    k: int = 10,
) -> list[Localisation]:
    """Localise decoded label images (with optional 16-bit disparity or depth images, same order).

    ``names`` name the label images and ``depth_names`` the disparity or depth images in error
    messages (``labels: NAME: reason``)."""
    from mapping.urban.route import Frame

    cfg = index.cfg
    names = names or [f"#{n}" for n in range(len(labels))]
    for field, extra in (("disparity", disparity), ("depth", depth)):
        if extra is not None and len(extra) != len(labels):
            raise LocalisationInputError(f"{field}: {len(extra)} image(s) for {len(labels)} label image(s)")
    if disparity is not None and (camera is None or camera.baseline is None):
        raise LocalisationInputError("camera: disparity needs a camera with fx and a baseline")
    frame = Frame("query", 0.0, 0, np.zeros(4), camera, np.zeros(4))
    slots: list[SlotFeatures] = []
    for n, lab in enumerate(labels):
        if lab is None or lab.ndim != 2:
            raise LocalisationInputError(f"labels: {names[n]}: not a one-channel label image")
        dep = None
        if disparity is not None:
            assert camera is not None and camera.baseline is not None
            dep = depth_from_disparity_png(disparity[n], fx=camera.fx, baseline=camera.baseline)
        elif depth is not None:
            dep = depth_from_mm_png(depth[n])
        if dep is not None and dep.shape != lab.shape:
            field = "disparity" if disparity is not None else "depth"
            who = depth_names[n] if depth_names else names[n]
            raise LocalisationInputError(
                f"{field}: {who}: image size {dep.shape[::-1]} differs from its label image's {lab.shape[::-1]}"
            )
        slots.append(labels_to_slots(lab, dep, frame, classes=index.classes, cfg=cfg))
    desc = descriptors(SlotFeatures.stack(slots), case=cfg.descriptor)  # type: ignore[arg-type]
    return localise_descriptors(index, desc, k=k)


def _read(path: Path, field: str) -> np.ndarray:
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise LocalisationInputError(f"{field}: {path}: cannot read image")
    return img


def localise_images(
    index: LocalisationIndex,
    labels: list[Path],
    *,
    disparity: list[Path] | None = None,
    depth: list[Path] | None = None,
    camera: Camera | None = None,
    k: int = 10,
) -> list[Localisation]:
    """Localise label images (with optional disparity or depth PNGs, same order) against the index."""
    return localise_arrays(
        index, [_read(p, "labels") for p in labels], names=[str(p) for p in labels],
        depth_names=[str(p) for p in (disparity or depth or [])] or None,
        disparity=None if disparity is None else [_read(p, "disparity") for p in disparity],
        depth=None if depth is None else [_read(p, "depth") for p in depth],
        camera=camera, k=k,
    )  # fmt: skip
