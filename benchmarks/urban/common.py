"""Shared helpers of the urban benchmarks: routes, configs and result tables."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from benchmarks import provenance
from benchmarks.data import data_root

RESULTS = provenance.RESULTS
DATA = data_root()


def camvid_route(out: Path, *, data: Path = DATA / "camvid_segnet") -> Path:
    """The interleaved-halves CamVid route (see mapping.urban.camvid)."""
    from mapping.urban.camvid import build_camvid_route

    return build_camvid_route(data, out)


def load_camvid_route():  # type: ignore[no-untyped-def]
    """``(route, truth)`` of the CamVid route built in the temp folder (reused when there), ``truth`` the area of
    every frame in route order; None (after saying so) when the CamVid data is absent."""
    import tempfile

    from mapping.urban.route import read_route

    if not (DATA / "camvid_segnet").is_dir():
        print(f"skipped: {DATA / 'camvid_segnet'} not found")
        return None
    route = read_route(camvid_route(Path(tempfile.gettempdir()) / "semmap_urban_camvid"))
    return route, np.array([route.truth[n] for n in route.names])  # type: ignore[index]


def camvid_slots():  # type: ignore[no-untyped-def]
    """``(truth, slots, slots_image_plane)`` on the CamVid route: entity slots on the default centroids ("auto":
    flat ground, the route has no depth) and on image-plane ones; None when the data is absent."""
    from mapping.config import UrbanConfig
    from mapping.urban.features import route_slots

    loaded = load_camvid_route()
    if loaded is None:
        return None
    route, truth = loaded
    return truth, route_slots(route, cfg=UrbanConfig()), route_slots(route, cfg=UrbanConfig(monocular="image_plane"))


def write_results(name: str, payload: dict[str, object], table: str) -> None:
    """``results/<name>.json`` and ``results/<name>.md``, each with its provenance (command, commit, date)."""
    provenance.write_results(RESULTS / f"{name}.json", payload)
    provenance.write_results(RESULTS / f"{name}.md", table)


def fmt_pct(x: float | None) -> str:
    return "-" if x is None or (isinstance(x, float) and np.isnan(x)) else f"{100 * x:.1f}%"
