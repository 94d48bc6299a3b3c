"""The files a community result keeps beside its JSON: what localisation and the viewer need, and
pictures a person can look at without a viewer.

``OUT/``
  ``result.index.npz``   the localisation index (:func:`mapping.urban.pipeline.save_index`)
  ``layout.npz``         names, (N, 2) positions (poses, or a layout along the frame index), membership, confidence
  ``similarity.png``     the similarity matrix in time order with community strips (Urban-paper Fig. 3)
  ``route.png``          the route coloured by community
  ``thumbs/cC_I.png``    colourised label images of a few frames per community; ``thumbs.json`` lists them
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from mapping.urban.figures import (
    colourise_labels,
    route_layout,
    route_image,
    similarity_image,
    similarity_matrix,
    thumbnail_frames,
)
from mapping.urban.localisation import LocalisationIndex
from mapping.urban.route import Route

INDEX = "result.index.npz"
LAYOUT = "layout.npz"
SIMILARITY_PNG = "similarity.png"
ROUTE_PNG = "route.png"
THUMBS = "thumbs.json"


def _write_png(path: Path, rgb: np.ndarray) -> None:
    if not cv2.imwrite(str(path), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
        raise OSError(f"{path}: cannot write PNG")


def write_result_files(out: Path, route: Route, confidence: dict[str, float], *, per_community: int = 4) -> list[str]:
    """Write the layout, pictures and thumbnails of a result whose index is ``out/result.index.npz``;
    returns the names written (relative to ``out``)."""
    index = LocalisationIndex.load(out / INDEX)
    names, membership = index.names, index.membership
    poses = np.array([f.pose for f in route.frames]) if route.frames else None
    xy, from_poses = route_layout(poses, len(names))
    conf = np.array([confidence.get(n, 1.0) for n in names])
    np.savez_compressed(out / LAYOUT, names=np.array(names), xy=xy, from_poses=np.array(from_poses),
                        membership=membership, confidence=conf)  # fmt: skip
    sim, shown = similarity_matrix(index.descriptors, index.cfg.similarity)
    _write_png(out / SIMILARITY_PNG, similarity_image(sim, membership[shown]))
    _write_png(out / ROUTE_PNG, route_image(xy, membership))
    (out / "thumbs").mkdir(exist_ok=True)
    listing: dict[str, list[dict[str, object]]] = {}
    written = [INDEX, LAYOUT, SIMILARITY_PNG, ROUTE_PNG, THUMBS]
    for c, frames in thumbnail_frames(membership, per_community=per_community).items():
        for i in frames:
            path = route.frames[i].labels
            lab = None if path is None else cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
            if lab is None or lab.ndim != 2:
                continue
            name = f"thumbs/c{c}_{i}.png"
            _write_png(out / name, colourise_labels(lab, route.classes))
            listing.setdefault(str(c), []).append({"frame": names[i], "index": i, "file": name})
            written.append(name)
    (out / THUMBS).write_text(json.dumps(listing))
    return written


@dataclass(frozen=True)
class ResultLayout:
    """``layout.npz`` read back (what the viewer draws)."""

    names: list[str]
    xy: np.ndarray  # (N, 2)
    from_poses: bool
    membership: np.ndarray  # (N,)
    confidence: np.ndarray  # (N,)

    @staticmethod
    def load(out: Path) -> ResultLayout:
        z = np.load(out / LAYOUT, allow_pickle=False)
        return ResultLayout([str(n) for n in z["names"]], z["xy"], bool(z["from_poses"]), z["membership"],
                            z["confidence"])  # fmt: skip
