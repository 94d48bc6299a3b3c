"""Per-frame feature extraction: label image -> entities -> 3-D centroids -> slot arrays (§3.1)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Literal
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import cv2
import numpy as np

from mapping.config import UrbanConfig
from mapping.errors import InputError
from mapping.urban.centroids import (
    depth_from_disparity_png,
    depth_from_mm_png,
    disparity_sgbm,
    entity_centroids,
)
from mapping.urban.classes import ClassTable
from mapping.urban.descriptors import SlotFeatures, frame_slots
from mapping.urban.entities import extract_entities, min_area_pixels
from mapping.urban.route import Frame, Route


def read_image(path: object, *, frames_file: object, line: int, field: str, flags: int) -> np.ndarray:
    img = cv2.imread(str(path), flags)
    if img is None:
        raise InputError(str(frames_file), line, field, f"cannot read image {path}")
    return img


def has_depth(frame: Frame) -> bool:
    """Whether :func:`frame_depth` finds depth for the frame (disparity or a stereo pair with a baseline, or depth)."""
    cam = frame.camera
    baseline = cam is not None and cam.baseline is not None
    return (frame.disparity is not None and baseline) or frame.depth is not None or (
        frame.left is not None and frame.right is not None and baseline
    )


def monocular_mode(cfg: UrbanConfig, route: Route | None = None) -> Literal["image_plane", "flat_ground"]:
    """The centroid fallback for frames without depth: ``cfg.monocular``, or with ``"auto"`` (the default, not in
    the paper) ``flat_ground`` when the route has no depth at all (a monocular route such as CamVid: it scores
    higher than the image plane on held-out CamVid sequence pairs and on the whole route, docs/urban.md) and
    ``image_plane`` when it has (its depth-less frames, and label-only queries localised against its metric
    index, matched the metric descriptors better on the image plane). Without a route (one frame): flat_ground."""
    if cfg.monocular != "auto":
        return cfg.monocular
    if route is not None and any(has_depth(f) for f in route.frames):
        return "image_plane"
    return "flat_ground"


def resolve_monocular(cfg: UrbanConfig, route: Route) -> UrbanConfig:
    """``cfg`` with ``monocular`` resolved for ``route`` (:func:`monocular_mode`); saved in the localisation index,
    so that query frames get the route's fallback."""
    mode = monocular_mode(cfg, route)
    return cfg if mode == cfg.monocular else cfg.model_copy(update={"monocular": mode})


def frame_depth(frame: Frame, *, cfg: UrbanConfig, frames_file: object, stride: int = 1) -> np.ndarray | None:
    """Depth in metres (NaN invalid) from disparity, depth or a stereo pair; None when the frame has none.
    ``stride`` keeps every n-th row/column (converting only what is used)."""
    cam = frame.camera
    if frame.disparity is not None and cam is not None and cam.baseline is not None:
        png = read_image(frame.disparity, frames_file=frames_file, line=frame.line, field="disparity",
                         flags=cv2.IMREAD_UNCHANGED)  # fmt: skip
        return depth_from_disparity_png(png[::stride, ::stride], fx=cam.fx, baseline=cam.baseline)
    if frame.depth is not None:
        png = read_image(frame.depth, frames_file=frames_file, line=frame.line, field="depth",
                         flags=cv2.IMREAD_UNCHANGED)  # fmt: skip
        return depth_from_mm_png(png[::stride, ::stride])
    if frame.left is not None and frame.right is not None and cam is not None and cam.baseline is not None:
        gray = cv2.IMREAD_GRAYSCALE
        left = read_image(frame.left, frames_file=frames_file, line=frame.line, field="left", flags=gray)
        right = read_image(frame.right, frames_file=frames_file, line=frame.line, field="right", flags=gray)
        disp = disparity_sgbm(left, right, num_disparities=cfg.sgbm_num_disparities, block_size=cfg.sgbm_block_size)
        with np.errstate(divide="ignore"):
            return np.where(disp > 0, cam.fx * cam.baseline / disp, np.nan).astype(np.float32)[::stride, ::stride]
    return None


def labels_to_slots(
    labels: np.ndarray,
    depth: np.ndarray | None,
    frame: Frame | None,
    *,
    classes: ClassTable,
    cfg: UrbanConfig,
    prestrided: bool = False,
) -> SlotFeatures:
    """One frame's slot features from its label image and optional depth.

    With ``cfg.pixel_stride`` > 1 every n-th row and column is used (intrinsics scaled to match): a
    speed choice, not the paper's; blobs above the area threshold keep their centroids within a pixel.
    """
    camera = None if frame is None else frame.camera
    if depth is not None and depth.shape != labels.shape:
        raise ValueError(f"depth shape {depth.shape} differs from label shape {labels.shape}")
    st = cfg.pixel_stride
    if st > 1:
        if not prestrided:
            labels = labels[::st, ::st]
            depth = None if depth is None else depth[::st, ::st]
        if camera is not None:
            camera = camera.model_copy(
                update={"fx": camera.fx / st, "fy": camera.fy / st, "cx": camera.cx / st, "cy": camera.cy / st}
            )
    ents = extract_entities(
        labels,
        classes=classes,
        max_per_class=cfg.max_entities_per_class,
        min_area=min_area_pixels(labels.shape, cfg.min_entity_fraction),
        connectivity=8 if cfg.connectivity == 8 else 4,
    )
    pts = entity_centroids(
        ents, depth=depth, camera=camera, shape=labels.shape,
        max_depth=cfg.max_depth, monocular=monocular_mode(cfg), camera_height=cfg.camera_height,
        image_plane_scale=cfg.image_plane_scale,
    )  # fmt: skip
    return frame_slots(ents, pts, entity_classes=classes.entity_classes, max_per_class=cfg.max_entities_per_class)


def frame_slots_from_files(frame: Frame, *, classes: ClassTable, cfg: UrbanConfig, frames_file: object) -> SlotFeatures:
    labels = read_image(frame.labels, frames_file=frames_file, line=frame.line, field="labels",
                        flags=cv2.IMREAD_UNCHANGED)  # fmt: skip
    if labels.ndim != 2:
        raise InputError(str(frames_file), frame.line, "labels", f"label image must have one channel: {frame.labels}")
    st = cfg.pixel_stride
    depth = frame_depth(frame, cfg=cfg, frames_file=frames_file, stride=st)
    small = labels[::st, ::st]
    if depth is not None and depth.shape != small.shape:
        key = "disparity" if frame.disparity else "depth" if frame.depth else "left"
        raise InputError(str(frames_file), frame.line, key, "image size differs from the label image's")
    return labels_to_slots(small, depth, frame, classes=classes, cfg=cfg, prestrided=True)


def _worker_init() -> None:
    """A pool worker: one OpenCV thread (the pool already has a process per core; OpenCV's own threads
    would oversubscribe them, and its parallel labelling costs ~1.6x the CPU of the serial one), and
    terminated when the process that started it dies (Linux, even by kill -9)."""
    import ctypes
    import signal
    import sys

    cv2.setNumThreads(1)

    if sys.platform.startswith("linux"):
        pr_set_pdeathsig = 1
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGTERM))


def _chunk_worker(args: tuple[list[Frame], ClassTable, UrbanConfig, str]) -> SlotFeatures:
    frames, classes, cfg, ff = args
    return SlotFeatures.stack([frame_slots_from_files(f, classes=classes, cfg=cfg, frames_file=ff) for f in frames])


def route_slots(
    route: Route,
    *,
    cfg: UrbanConfig,
    progress: Callable[[float], None] | None = None,
    should_cancel: Callable[[], bool] | None = None,
    chunk: int = 100,
) -> SlotFeatures:
    """Slot features of every frame of a route, in chunks over ``cfg.workers`` processes (the monocular fallback
    resolved for the route, :func:`resolve_monocular`)."""
    from mapping.urban.communities import Cancelled

    cfg = resolve_monocular(cfg, route)

    ff = str(route.root / "frames.jsonl")
    chunks = [route.frames[i : i + chunk] for i in range(0, len(route.frames), chunk)]
    out: list[SlotFeatures] = []
    jobs = [(c, route.classes, cfg, ff) for c in chunks]
    threads = cv2.getNumThreads()
    if cfg.workers <= 1 or len(chunks) <= 1:
        # In this process too, one OpenCV thread: its parallel labelling costs ~1.4x the CPU for little
        # wall time, and the thread count is put back afterwards.
        cv2.setNumThreads(1)
        results = map(_chunk_worker, jobs)
        pool = None
    else:
        # forkserver, not fork: a forked worker would inherit the host process's open sockets and files
        # (in the server: its listening socket, which then outlives a kill -9 of the server).
        pool = ProcessPoolExecutor(
            max_workers=cfg.workers, mp_context=multiprocessing.get_context("forkserver"), initializer=_worker_init
        )
        results = pool.map(_chunk_worker, jobs)
    try:
        for n, r in enumerate(results):
            out.append(r)
            if progress is not None:
                progress((n + 1) / len(chunks))
            if should_cancel is not None and should_cancel():
                raise Cancelled("cancelled during feature extraction")
    finally:
        if pool is not None:
            pool.shutdown(wait=False, cancel_futures=True)
        else:
            cv2.setNumThreads(threads)
    return SlotFeatures.stack(out)
