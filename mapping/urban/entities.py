"""Discrete entities of a label image (Urban-paper §3.1).

The paper traces entity boundaries with Moore-neighbour tracing; the blobs such tracing encloses
are exactly the 8-connected components of each class mask, which ``cv2.connectedComponentsWithStats``
labels in one pass (and also gives areas and boxes). Holes inside a blob stay in the blob's outer
boundary for the tracer but are not pixels of the component here; centroids use the pixels, so a hole
only removes pixels that were never of that class.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np

from mapping.urban.classes import ClassTable

Side = Literal["left", "right"]


@dataclass(frozen=True)
class Entity:
    """One blob of one class. ``rows``/``cols`` are its pixels; ``slot`` orders a class's blobs left to right."""

    cls: int
    slot: int
    side: Side
    area: int
    u: float  # mean column (pixels)
    v: float  # mean row (pixels)
    rows: np.ndarray
    cols: np.ndarray


def min_area_pixels(shape: tuple[int, int], fraction: float) -> int:
    """The area threshold in pixels for an image of ``shape`` (fraction of its area, at least 1 px)."""
    return max(1, int(round(fraction * shape[0] * shape[1])))


def extract_entities(
    labels: np.ndarray,
    *,
    classes: ClassTable,
    max_per_class: int = 2,
    min_area: int = 1,
    connectivity: Literal[4, 8] = 8,
) -> list[Entity]:
    """Entities of an (H, W) class-index image: per class the ``max_per_class`` largest blobs of at
    least ``min_area`` pixels, each on the side (left/right image half) holding most of its pixels;
    the road is always on the right (paper §3.1)."""
    if labels.ndim != 2:
        raise ValueError(f"label image must be 2-D, got shape {labels.shape}")
    h, w = labels.shape
    half = w / 2.0
    road = classes.index("road")
    flat = labels.ravel()
    counts = np.bincount(flat if flat.dtype.kind == "u" else flat.astype(np.int64), minlength=max(classes.n, 1))
    out: list[Entity] = []
    for c in classes.entity_classes:
        if c >= counts.size or counts[c] < min_area:
            continue
        mask = (labels == c).view(np.uint8)  # bool and uint8 share a layout: no copy
        # Grana's block-based (BBDT) labelling with stats is ~1.7x faster here than the default (Spaghetti,
        # whose statistics pass dominates); both label the same components, only their numbering may differ.
        n, comp, stats, cents = cv2.connectedComponentsWithStatsWithAlgorithm(
            mask, connectivity, cv2.CV_32S, cv2.CCL_GRANA
        )
        areas = stats[1:, cv2.CC_STAT_AREA]
        order = np.argsort(-areas, kind="stable")
        keep = [int(i) + 1 for i in order[:max_per_class] if areas[i] >= min_area]
        # Slots go left to right so that "the building on the left" keeps its slot from frame to frame.
        keep.sort(key=lambda i: cents[i, 0])
        for slot, i in enumerate(keep):
            x0, y0, bw, bh = (int(s) for s in stats[i, :4])
            rr, cc = np.nonzero(comp[y0 : y0 + bh, x0 : x0 + bw] == i)
            rr += y0
            cc += x0
            area = int(stats[i, cv2.CC_STAT_AREA])
            left = int(np.count_nonzero(cc < half))
            side: Side = "right" if c == road or 2 * left <= area else "left"
            out.append(Entity(c, slot, side, area, float(cents[i, 0]), float(cents[i, 1]), rr, cc))
    return out
