"""A synthetic drive that returns to areas of distinct character (for tests and benchmarks).

The drive visits ``n_areas`` areas (styles of :mod:`synthetic_scene`), each twice or more: the first
pass in order, later passes in a seeded order with no area twice in a row. A revisit drives another
street of the same area (same character, other buildings and cars), and the truth gives it the same
area. Frames are 2 m apart. Labels pass through a segmenter-like noise model (boundary warping,
confused blobs, missed small objects, speckle) tuned so that the mIoU against the clean labels is
about 0.62, the paper's SegNet figure; the measured value is returned and written to ``route.json``.
Disparity PNGs are f·B/Z·256 with B = 0.12 m (the paper's rig), 0 for sky, with sub-pixel noise
and a few invalid holes as SGM leaves.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from mapping.urban.route import enu_to_gnss
from mapping.urban.synthetic_scene import (
    AREA_STYLES, BICYCLIST, BUILDING, CAR, FENCE, PERSON, POLE, ROAD, SIDEWALK, SIGN, SKY, TREE, UNLABELLED,
    MARKING, make_street, render, rig_for,
)  # fmt: skip

FRAME_SPACING = 2.0
N_CLASSES = 12
# A segmenter confuses neighbours: what a blob of class c is most often mistaken for.
_CONFUSION = {
    SKY: (BUILDING, TREE), BUILDING: (TREE, SKY, FENCE), POLE: (BUILDING, SIGN), MARKING: (ROAD,),
    ROAD: (SIDEWALK, MARKING), SIDEWALK: (ROAD, UNLABELLED), TREE: (BUILDING, SKY), SIGN: (POLE, BUILDING),
    FENCE: (BUILDING, SIDEWALK), CAR: (BUILDING, ROAD), PERSON: (BICYCLIST, SIDEWALK), BICYCLIST: (PERSON, CAR),
    UNLABELLED: (SIDEWALK, TREE),
}  # fmt: skip
_SMALL = (POLE, SIGN, PERSON, BICYCLIST, MARKING)


@dataclass(frozen=True)
class NoiseModel:
    """Segmenter-like label noise; the defaults give mIoU ≈ 0.62 on these drives (measured)."""

    warp_px: float = 3.5  # amplitude of the smooth boundary displacement field (at 480 px width)
    blobs: float = 3.5  # mean confused blobs per frame
    blob_px: float = 0.07  # blob radius as a share of the image width
    miss_small: float = 0.35  # probability a small-object class vanishes from a frame
    speckle: float = 0.002  # share of pixels set to a random class


def corrupt(labels: np.ndarray, rng: np.random.Generator, noise: NoiseModel) -> np.ndarray:
    """Noisy labels of one frame (the clean ones are the truth)."""
    h, w = labels.shape
    # 1. Smooth random displacement: boundaries wobble as with a real segmenter's blurry edges.
    coarse = rng.normal(0.0, noise.warp_px * w / 480.0, (2, 6, 8)).astype(np.float32)
    dx = cv2.resize(coarse[0], (w, h), interpolation=cv2.INTER_CUBIC)
    dy = cv2.resize(coarse[1], (w, h), interpolation=cv2.INTER_CUBIC)
    gx, gy = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    out = cv2.remap(labels, gx + dx, gy + dy, cv2.INTER_NEAREST, borderMode=cv2.BORDER_REPLICATE)
    # 2. Missed small objects: replaced by what lies just beside them.
    for c in _SMALL:
        m = out == c
        if m.any() and rng.random() < noise.miss_small:
            shifted = np.roll(out, int(max(3, w * 0.03)), axis=1)
            out[m] = np.where(shifted[m] == c, SIDEWALK, shifted[m])
    # 3. Confused blobs: an ellipse of a region takes a class it is often mistaken for.
    for _ in range(rng.poisson(noise.blobs)):
        cx, cy = int(rng.integers(0, w)), int(rng.integers(0, h))
        c = int(out[cy, cx])
        choices = _CONFUSION.get(c, (UNLABELLED,))
        r = max(2, int(rng.exponential(noise.blob_px) * w))
        blob = np.zeros((h, w), np.uint8)
        cv2.ellipse(blob, (cx, cy), (r, max(2, int(r * rng.uniform(0.4, 1.0)))), float(rng.uniform(0, 180)),
                    0, 360, 1, -1)  # fmt: skip
        out[(blob > 0) & (out == c)] = choices[int(rng.integers(0, len(choices)))]
    # 4. Speckle.
    sp = rng.random((h, w)) < noise.speckle
    out[sp] = rng.integers(0, N_CLASSES, int(sp.sum()))
    return out


def miou(truth: np.ndarray, pred: np.ndarray, n: int = N_CLASSES) -> float:
    """Mean IoU over classes present in either image set, from an accumulated confusion matrix."""
    cm = confusion(truth, pred, n)
    return miou_from_confusion(cm)


def confusion(truth: np.ndarray, pred: np.ndarray, n: int = N_CLASSES) -> np.ndarray:
    t = truth.ravel().astype(np.int64)
    p = pred.ravel().astype(np.int64)
    keep = (t < n) & (p < n)
    return np.bincount(t[keep] * n + p[keep], minlength=n * n).reshape(n, n)


def miou_from_confusion(cm: np.ndarray) -> float:
    tp = np.diag(cm).astype(float)
    denom = cm.sum(0) + cm.sum(1) - tp
    ok = denom > 0
    return float(np.mean(tp[ok] / denom[ok]))


def visit_schedule(n_areas: int, n_frames: int, rng: np.random.Generator) -> list[tuple[int, int]]:
    """(area, frames) per visit: every area once in order, then seeded revisits, ≥ ``n_frames`` in all.

    One area cannot be left and revisited: its drive is a single visit."""
    if n_areas < 1:
        raise ValueError("n_areas must be at least 1")
    if n_areas == 1:
        return [(0, max(int(n_frames), 5))]
    order = list(range(n_areas))
    while True:
        perm = [int(a) for a in rng.permutation(n_areas)]
        if perm[0] != order[-1]:
            break
    order += perm
    per = int(np.ceil(n_frames / len(order)))
    lengths = rng.integers(int(per * 0.8), int(per * 1.2) + 1, len(order))
    scale = n_frames / lengths.sum()
    lengths = np.maximum(np.ceil(lengths * max(scale, 1.0)).astype(int), 5)
    return [(int(a), int(n)) for a, n in zip(order, lengths.tolist())]


@dataclass(frozen=True)
class SimulatedRoute:
    root: Path
    n_frames: int
    areas: list[int]
    miou: float


def simulate_route(
    out: str | Path,
    *,
    rng: np.random.Generator,
    n_frames: int = 1500,
    n_areas: int = 5,
    width: int = 480,
    height: int = 360,
    noise: NoiseModel | None = NoiseModel(),
    rgb: bool = False,
    stereo: bool = False,
    gnss: bool = False,
    origin: tuple[float, float, float] = (41.1349, 24.8880, 50.0),
) -> SimulatedRoute:
    """Render a drive into ``out`` (frames.jsonl, labels/, disparity/, truth.jsonl, left/ right/ if asked)."""
    if not 1 <= n_areas <= len(AREA_STYLES):
        raise ValueError(f"n_areas must be 1..{len(AREA_STYLES)}")
    root = Path(out)
    for sub in ("labels", "disparity") + (("left",) if rgb or stereo else ()) + (("right",) if stereo else ()):
        (root / sub).mkdir(parents=True, exist_ok=True)
    rig = rig_for(width, height)
    lines: list[dict[str, object]] = []
    truth: list[int] = []
    cm = np.zeros((N_CLASSES, N_CLASSES), np.int64)
    # Each area is a district centred on its own spot; its streets cross there at different headings.
    centres = [np.array([600.0 * (a % 3), 600.0 * (a // 3)]) for a in range(n_areas)]
    visits_seen = [0] * n_areas
    idx = 0
    for area, n_visit in visit_schedule(n_areas, n_frames, rng):
        style = AREA_STYLES[area]
        street = make_street(style, n_visit * FRAME_SPACING, rng)
        heading = np.pi / 2 * visits_seen[area] + 0.3 * area
        # Each visit has its own light (another time of day), as the paper's three recording times.
        light = tuple(float(v) for v in rng.uniform(0.6, 1.25) * rng.uniform(0.9, 1.1, 3))
        visits_seen[area] += 1
        start = centres[area] - 0.5 * n_visit * FRAME_SPACING * np.array([np.cos(heading), np.sin(heading)])
        for k in range(n_visit):
            s = k * FRAME_SPACING
            labels, depth, image = render(street, s, rig, rgb=rgb or stereo, light=light)  # type: ignore[arg-type]
            noisy = corrupt(labels, rng, noise) if noise is not None else labels
            cm += confusion(labels, noisy)
            name = f"{idx:06d}"
            cv2.imwrite(str(root / "labels" / f"{name}.png"), noisy)
            disp = np.where(np.isfinite(depth), rig.fx * rig.baseline / np.maximum(depth, 1e-3), 0.0)
            disp = np.where(disp > 0, disp + rng.normal(0.0, 0.1, disp.shape), 0.0)
            disp[rng.random(disp.shape) < 0.03] = 0.0  # SGM-like holes
            cv2.imwrite(str(root / "disparity" / f"{name}.png"), np.clip(disp * 256.0, 0, 65535).astype(np.uint16))
            rec: dict[str, object] = {"frame": name, "t": round(idx * 0.2, 3)}
            xy = start + s * np.array([np.cos(heading), np.sin(heading)])
            if gnss:
                lla = enu_to_gnss(np.array([[xy[0], xy[1], 0.0]]), origin)[0]
                rec["gnss"] = [round(float(lla[0]), 9), round(float(lla[1]), 9), round(float(lla[2]), 3)]
            else:
                rec["pose"] = [round(float(xy[0]), 3), round(float(xy[1]), 3), 0.0, round(float(heading), 6)]
            rec["labels"] = f"labels/{name}.png"
            rec["disparity"] = f"disparity/{name}.png"
            if image is not None:
                cv2.imwrite(str(root / "left" / f"{name}.png"), image[..., ::-1])
                rec["left"] = f"left/{name}.png"
            if stereo:
                _, _, right = render(street, s, rig, lateral=-rig.baseline, rgb=True,
                                     light=light)  # type: ignore[arg-type]  # fmt: skip
                assert right is not None
                cv2.imwrite(str(root / "right" / f"{name}.png"), right[..., ::-1])
                rec["right"] = f"right/{name}.png"
            if idx == 0:
                rec["camera"] = {"fx": rig.fx, "fy": rig.fx, "cx": rig.cx, "cy": rig.cy, "baseline": rig.baseline}
            lines.append(rec)
            truth.append(area)
            idx += 1
    (root / "frames.jsonl").write_text("".join(json.dumps(r) + "\n" for r in lines))
    (root / "truth.jsonl").write_text(
        "".join(json.dumps({"frame": r["frame"], "area": a}) + "\n" for r, a in zip(lines, truth))
    )
    m = miou_from_confusion(cm)
    (root / "route.json").write_text(json.dumps({"generator": "semmap simulate-route", "frames": idx,
                                                 "areas": n_areas, "miou": round(m, 4)}) + "\n")  # fmt: skip
    return SimulatedRoute(root, idx, truth, m)
