"""The occupancy grid in the nav2 ``map_server`` convention: a binary PGM and its YAML, and an archive of both.

The image is trinary (0 occupied, 254 free, 205 unknown; row 0 at the top); ``origin`` is the world pose of the
image's lower-left pixel, so cell ``(col, row)`` covers ``x = origin_x + col * resolution`` and
``y = origin_y + (height - 1 - row) * resolution`` (each one ``resolution`` wide).
"""

from __future__ import annotations

import gzip
import io
import tarfile

import numpy as np
from numpy.typing import NDArray

OCCUPIED_THRESH = 0.65
FREE_THRESH = 0.25


def pgm_bytes(image: NDArray[np.uint8]) -> bytes:
    """Binary (P5) PGM of ``image``, max value 255."""
    h, w = image.shape
    return f"P5\n{w} {h}\n255\n".encode() + np.ascontiguousarray(image, dtype=np.uint8).tobytes()


def map_yaml(image_name: str, origin: NDArray[np.float64], resolution: float) -> str:
    """The map_server YAML next to the PGM called ``image_name``."""
    return (
        f"image: {image_name}\nmode: trinary\nresolution: {resolution}\n"
        f"origin: [{origin[0]:.6f}, {origin[1]:.6f}, 0.0]\nnegate: 0\n"
        f"occupied_thresh: {OCCUPIED_THRESH}\nfree_thresh: {FREE_THRESH}\n"
    )


def occupancy_archive(image: NDArray[np.uint8], origin: NDArray[np.float64], resolution: float, *, name: str = "map") -> bytes:
    """A ``.tar.gz`` of ``NAME/NAME.pgm`` and ``NAME/NAME.yaml`` (unpack and ``map_server`` loads the YAML)."""
    files = {f"{name}.pgm": pgm_bytes(image), f"{name}.yaml": map_yaml(f"{name}.pgm", origin, resolution).encode()}
    raw = io.BytesIO()
    with tarfile.open(fileobj=raw, mode="w") as tar:
        for fname, data in files.items():
            info = tarfile.TarInfo(f"{name}/{fname}")  # mtime 0: the same grid gives the same bytes
            info.size = len(data)
            info.mode = 0o644
            tar.addfile(info, io.BytesIO(data))
    return gzip.compress(raw.getvalue(), mtime=0)
