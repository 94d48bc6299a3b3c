"""3-D entity centroids from disparity, depth or a stereo pair (Urban-paper §3.1), and the monocular fallback.

Camera points are in the optical frame (x right, y down, z forward). World points use the route's
local frame: vehicle pose ``[x, y, z, yaw]`` and the camera's pose in the vehicle frame (x forward,
y left, z up), as the contract states.
"""

from __future__ import annotations

from typing import Literal

import cv2
import numpy as np

from mapping.urban.entities import Entity
from mapping.urban.route import Camera

# Above this many pixels an entity's median uses a regular subsample: the median of 4000 pixels is
# within a pixel's depth of the full median for the blobs seen here, and it keeps a frame ~ms.
_MEDIAN_SAMPLE = 4000


def depth_from_disparity_png(png: np.ndarray, *, fx: float, baseline: float) -> np.ndarray:
    """(H, W) uint16 PNG value = disparity·256 (0 invalid) -> depth Z = f·B/d in metres, NaN where invalid."""
    d = png.astype(np.float32) / 256.0
    with np.errstate(divide="ignore"):
        z = np.where(d > 0, np.float32(fx * baseline) / d, np.nan)
    return z.astype(np.float32)


def depth_from_mm_png(png: np.ndarray) -> np.ndarray:
    """(H, W) uint16 millimetres (0 invalid) -> metres, NaN where invalid."""
    return np.where(png > 0, png.astype(np.float32) / 1000.0, np.nan).astype(np.float32)


def disparity_sgbm(
    left: np.ndarray, right: np.ndarray, *, num_disparities: int = 128, block_size: int = 5
) -> np.ndarray:
    """Semi-Global Matching (OpenCV StereoSGBM) on a rectified pair -> disparity in pixels, 0 where invalid."""
    gl = left if left.ndim == 2 else cv2.cvtColor(left, cv2.COLOR_BGR2GRAY)
    gr = right if right.ndim == 2 else cv2.cvtColor(right, cv2.COLOR_BGR2GRAY)
    channels = 1
    sgbm = cv2.StereoSGBM_create(
        minDisparity=0,
        numDisparities=num_disparities,
        blockSize=block_size,
        P1=8 * channels * block_size**2,  # the smoothness penalties OpenCV's stereo sample uses
        P2=32 * channels * block_size**2,
        disp12MaxDiff=1,
        uniquenessRatio=10,
        speckleWindowSize=100,
        speckleRange=2,
        mode=cv2.STEREO_SGBM_MODE_SGBM,
    )
    disp = sgbm.compute(gl, gr).astype(np.float32) / 16.0  # fixed point with 4 fractional bits
    disp[disp <= 0] = 0.0
    return disp


def _robust_sample(e: Entity) -> tuple[np.ndarray, np.ndarray]:
    if e.rows.size <= _MEDIAN_SAMPLE:
        return e.rows, e.cols
    step = int(np.ceil(e.rows.size / _MEDIAN_SAMPLE))
    return e.rows[::step], e.cols[::step]


def _row_medians(a: np.ndarray) -> np.ndarray:
    """``np.median(a, axis=1)`` of a finite (3, n) array, the same values in one partition call.

    np.median's per-call overhead (NaN checks, axis handling) is most of its cost at these sizes;
    z's median in float64 is the exact mean of two float32 values, which rounds back to the float32
    median exactly, so the slots are bit-identical to three separate medians."""
    n = a.shape[1]
    h = n // 2
    if n % 2:
        return np.partition(a, h, axis=1)[:, h]
    part = np.partition(a, (h - 1, h), axis=1)
    return (part[:, h - 1] + part[:, h]) / 2.0


def entity_centroids(
    entities: list[Entity],
    *,
    depth: np.ndarray | None,
    camera: Camera | None,
    shape: tuple[int, int],
    max_depth: float = 80.0,
    monocular: Literal["image_plane", "flat_ground"] = "image_plane",
    camera_height: float = 1.5,
    image_plane_scale: float = 20.0,
) -> np.ndarray:
    """(E, 3) optical-frame centroids: per-axis median of the back-projected valid pixels (robust to holes).

    Pixels with no depth are left out and depths beyond ``max_depth`` are clipped to it; an entity
    with no valid pixel (the sky) sits at ``max_depth`` along its mean ray. Without depth:
    ``image_plane`` puts the pixel centroid on a plane, in image widths × ``image_plane_scale`` metres (not metric, documented);
    ``flat_ground`` ranges the blob's lowest pixel on the ground plane ``camera_height`` below the camera.
    """
    h, w = shape
    out = np.zeros((len(entities), 3))
    if not entities:
        return out
    cam = camera or Camera(fx=float(w), fy=float(w), cx=w / 2.0, cy=h / 2.0)  # ~53° HFOV guess when unknown
    flat_depth = None if depth is None else depth.ravel()
    for k, e in enumerate(entities):
        rr, cc = _robust_sample(e)
        if flat_depth is not None:
            z = flat_depth[rr * w + cc]  # one flat gather is ~2x faster than 2-D fancy indexing
            valid = np.isfinite(z)
            if valid.any():
                rr, cc, z = rr[valid], cc[valid], np.minimum(z[valid], max_depth)
            else:  # nothing measured (sky, or a hole the size of the blob): far along its mean ray
                z = np.full(rr.shape, max_depth)
            xyz = np.empty((3, z.size))
            xyz[0] = (cc - cam.cx) * z / cam.fx
            xyz[1] = (rr - cam.cy) * z / cam.fy
            xyz[2] = z
            out[k] = _row_medians(xyz)
        elif monocular == "image_plane":
            out[k] = ((e.u - w / 2.0) / w * image_plane_scale, (e.v - h / 2.0) / w * image_plane_scale, 0.0)
        else:
            v_bottom = float(e.rows.max())
            z = cam.fy * camera_height / (v_bottom - cam.cy) if v_bottom > cam.cy + 1.0 else max_depth
            z = min(z, max_depth)
            out[k] = ((e.u - cam.cx) * z / cam.fx, (e.v - cam.cy) * z / cam.fy, z)
    return out


def yaw_matrix(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# Optical (x right, y down, z forward) -> vehicle/camera-body (x forward, y left, z up).
_OPTICAL_TO_BODY = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def optical_to_world(points: np.ndarray, *, pose: np.ndarray, camera_pose: np.ndarray) -> np.ndarray:
    """(N, 3) optical-frame points -> world frame via the camera's vehicle pose and the vehicle's pose."""
    body = points @ _OPTICAL_TO_BODY.T
    in_vehicle = body @ yaw_matrix(camera_pose[3]).T + camera_pose[:3]
    return in_vehicle @ yaw_matrix(pose[3]).T + pose[:3]
