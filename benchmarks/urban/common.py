"""Shared helpers of the urban benchmarks: routes, configs and result tables."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
RESULTS = REPO / "benchmarks" / "results"
DATA = REPO.parent / "shared" / "data"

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
    RESULTS.mkdir(parents=True, exist_ok=True)
    (RESULTS / f"{name}.json").write_text(json.dumps(payload, indent=1, default=float) + "\n")
    (RESULTS / f"{name}.md").write_text(table)


def fmt_pct(x: float | None) -> str:
    return "-" if x is None or (isinstance(x, float) and np.isnan(x)) else f"{100 * x:.1f}%"
