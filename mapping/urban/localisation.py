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
    cfg = index.cfg
    slots: list[SlotFeatures] = []
    for n, lp in enumerate(labels):
        lab = cv2.imread(str(lp), cv2.IMREAD_UNCHANGED)
        if lab is None or lab.ndim != 2:
            raise ValueError(f"{lp}: not a one-channel label image")
        dep = None
        if disparity is not None:
            if camera is None or camera.baseline is None:
                raise ValueError("disparity needs a camera with a baseline")
            dep = depth_from_disparity_png(cv2.imread(str(disparity[n]), cv2.IMREAD_UNCHANGED), fx=camera.fx,
                                           baseline=camera.baseline)  # fmt: skip
        elif depth is not None:
            dep = depth_from_mm_png(cv2.imread(str(depth[n]), cv2.IMREAD_UNCHANGED))
        from mapping.urban.route import Frame

        frame = Frame("query", 0.0, 0, np.zeros(4), camera, np.zeros(4))
        slots.append(labels_to_slots(lab, dep, frame, classes=index.classes, cfg=cfg))
    desc = descriptors(SlotFeatures.stack(slots), case=cfg.descriptor)  # type: ignore[arg-type]
    return localise_descriptors(index, desc, k=k)
