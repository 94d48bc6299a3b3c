"""Pictures of a community result: the similarity matrix (Urban-paper Fig. 3), the route coloured by
community, colourised label thumbnails. Pure functions over numpy arrays (RGB ``uint8`` images)."""

from __future__ import annotations

import colorsys

import cv2
import numpy as np

from mapping.urban.classes import ClassTable, canonical_name
from mapping.urban.similarity import pairwise, prepare

# CamVid's published label colours (RGB), by the contract's class names.
CLASS_COLOURS: dict[str, tuple[int, int, int]] = {
    "sky": (128, 128, 128), "building": (128, 0, 0), "pole": (192, 192, 128), "road_marking": (255, 69, 0),
    "road": (128, 64, 128), "sidewalk": (60, 40, 222), "tree": (128, 128, 0), "sign_symbol": (192, 128, 128),
    "fence": (64, 64, 128), "car": (64, 0, 128), "person": (64, 64, 0), "bicyclist": (0, 128, 192),
}  # fmt: skip


def community_colours(membership: np.ndarray) -> np.ndarray:
    """(N, 3) ``uint8`` RGB per frame: a stable, well-spread colour per community (golden-ratio hues)."""
    m = np.asarray(membership, dtype=np.int64)
    n = int(m.max()) + 1 if m.size else 0
    table = np.array([colorsys.hsv_to_rgb((c * 0.618033988749895) % 1.0, 0.75, 0.95) for c in range(n)]).reshape(-1, 3)
    return (table * 255).round().astype(np.uint8)[m]


def route_layout(poses: np.ndarray | None, n: int, *, row: int = 100) -> tuple[np.ndarray, bool]:
    """(N, 2) positions of the frames and whether they are the route's poses.

    Without poses (any NaN), frames are laid out along their index, back and forth in rows of
    ``row`` frames 1 m apart, rows 10 m apart, so consecutive frames stay neighbours."""
    if poses is not None and len(poses) == n and np.isfinite(poses[:, :2]).all():
        return np.asarray(poses[:, :2], dtype=np.float64), True
    i = np.arange(n)
    r, c = np.divmod(i, row)
    x = np.where(r % 2 == 0, c, row - 1 - c).astype(np.float64)
    return np.column_stack([x, -10.0 * r]), False


def similarity_matrix(desc: np.ndarray, similarity: str, *, max_frames: int = 1500) -> tuple[np.ndarray, np.ndarray]:
    """The (n, n) similarity of the route's frames in time order (every s-th frame above ``max_frames``)
    and the frame indices it shows."""
    step = max(1, int(np.ceil(len(desc) / max_frames)))
    shown = np.arange(0, len(desc), step)
    x = prepare(desc[shown], similarity)
    return np.clip(pairwise(x, x, similarity), 0.0, 1.0), shown


def similarity_image(sim: np.ndarray, membership: np.ndarray, *, strip: int = 12) -> np.ndarray:
    """(n + strip, n + strip, 3) RGB: the similarity matrix (viridis, 1 = bright) with each frame's
    community colour in a strip along the top and the left, as the paper's Fig. 3 shows the blocks."""
    grey = (np.clip(sim, 0.0, 1.0) * 255).round().astype(np.uint8)
    body = cv2.cvtColor(cv2.applyColorMap(grey, cv2.COLORMAP_VIRIDIS), cv2.COLOR_BGR2RGB)
    n = len(sim)
    colours = community_colours(membership)
    out = np.full((n + strip, n + strip, 3), 255, np.uint8)
    out[strip:, strip:] = body
    out[: strip - 2, strip:] = colours[None, :, :]
    out[strip:, : strip - 2] = colours[:, None, :]
    return out


def route_image(xy: np.ndarray, membership: np.ndarray, *, size: int = 800, margin: int = 20) -> np.ndarray:
    """(H, W, 3) RGB, the longer side ``size``: the route drawn as segments coloured by the community of
    the frame they start at, north up."""
    xy = np.asarray(xy, dtype=np.float64)
    lo, hi = xy.min(axis=0), xy.max(axis=0)
    span = max(float((hi - lo).max()), 1e-9)
    scale = (size - 2 * margin) / span
    w = int(round((hi[0] - lo[0]) * scale)) + 2 * margin
    h = int(round((hi[1] - lo[1]) * scale)) + 2 * margin
    px = np.column_stack([(xy[:, 0] - lo[0]) * scale + margin, (hi[1] - xy[:, 1]) * scale + margin])
    px = px.round().astype(np.int32)
    img = np.full((h, w, 3), 255, np.uint8)
    colours = community_colours(membership)
    for i in range(len(px) - 1):
        cv2.line(img, tuple(px[i]), tuple(px[i + 1]), tuple(int(v) for v in colours[i]), 3, cv2.LINE_AA)
    for p, c in zip(px, colours):
        cv2.circle(img, tuple(p), 2, tuple(int(v) for v in c), -1)
    return img


def colourise_labels(labels: np.ndarray, classes: ClassTable, *, width: int | None = 160) -> np.ndarray:
    """RGB picture of a class-index image (CamVid colours; unknown classes and unlabelled black),
    resized to ``width`` pixels wide with nearest-neighbour sampling."""
    lut = np.zeros((max(int(labels.max()) + 1, classes.n, 256), 3), np.uint8)
    for i, name in enumerate(classes.names):
        if i != classes.unlabelled:
            lut[i] = CLASS_COLOURS.get(canonical_name(name), (0, 0, 0))
    if classes.unlabelled < len(lut):
        lut[classes.unlabelled] = 0
    rgb = lut[labels.astype(np.int64)]
    if width is not None and labels.shape[1] != width:
        h = max(1, int(round(labels.shape[0] * width / labels.shape[1])))
        rgb = cv2.resize(rgb, (width, h), interpolation=cv2.INTER_NEAREST)
    return rgb


def thumbnail_frames(membership: np.ndarray, *, per_community: int = 4) -> dict[int, list[int]]:
    """Per community, ``per_community`` frame indices spread evenly over its frames (time order)."""
    m = np.asarray(membership)
    out: dict[int, list[int]] = {}
    for c in range(int(m.max()) + 1 if m.size else 0):
        idx = np.flatnonzero(m == c)
        if len(idx):
            pick = np.unique(np.linspace(0, len(idx) - 1, min(per_community, len(idx))).round().astype(int))
            out[c] = [int(idx[p]) for p in pick]
    return out
