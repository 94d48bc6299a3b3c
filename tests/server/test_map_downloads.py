"""``GET /api/sessions/{id}/map?format=``: every download format parses, and says what the map says."""

from __future__ import annotations

import io
import json
import math
import tarfile

import numpy as np
import pytest
import yaml
from PIL import Image

from mapping.events import ScanEvent, event_from_record
from mapping.export import FORMATS
from mapping.geometry import compose
from mapping.map_export import returned_beams
from service_helpers import post_tour


@pytest.fixture(scope="module")
def mapped(tmp_path_factory, tour_records):
    """One finished two-particle session of the one-room tour: (client, session id, semantic map)."""
    from service_helpers import ServerProcess

    server = ServerProcess(tmp_path_factory.mktemp("downloads") / "data")
    try:
        c = server.client()
        c.timeout = 300.0
        sid = c.post("/api/sessions", json={"particles": 2, "seed": 0}).json()["id"]
        post_tour(c, sid, tour_records)
        assert c.post(f"/api/sessions/{sid}/finish").json()["state"] == "finished"
        yield c, sid, c.get(f"/api/sessions/{sid}/map").json()
    finally:
        server.stop()


def _get(c, sid, fmt, **params):
    r = c.get(f"/api/sessions/{sid}/map", params={"format": fmt, **params})
    assert r.status_code == 200, r.text
    assert r.headers["content-type"].startswith(FORMATS[fmt][0].split(";")[0])
    return r


def test_default_and_semantic_map_are_the_same_bytes(mapped) -> None:
    c, sid, doc = mapped
    plain = c.get(f"/api/sessions/{sid}/map")
    assert plain.headers["content-type"] == "application/json" and "content-disposition" not in plain.headers
    assert _get(c, sid, "semantic-map").content == plain.content
    assert json.loads(plain.content) == doc


def test_unknown_format_is_422_naming_the_field_and_the_allowed_values(mapped) -> None:
    c, sid, _ = mapped
    r = c.get(f"/api/sessions/{sid}/map", params={"format": "shapefile"})
    assert r.status_code == 422
    detail = r.json()["detail"]
    assert detail.startswith("format: ")
    assert all(f"'{f}'" in detail for f in FORMATS), detail


def test_tum_is_the_trajectory(mapped) -> None:
    c, sid, _ = mapped
    r = _get(c, sid, "tum")
    assert r.headers["content-disposition"] == f'attachment; filename="session-{sid}-map.tum"'
    assert r.text == c.get(f"/api/sessions/{sid}/trajectory").text
    rows = [[float(v) for v in line.split()] for line in r.text.splitlines()]
    assert rows and all(len(row) == 8 for row in rows)
    assert all(b[0] >= a[0] for a, b in zip(rows, rows[1:]))
    assert all(math.isclose(sum(q * q for q in row[4:]), 1.0, rel_tol=1e-6) for row in rows)


def _ring_area(ring: list[list[float]]) -> float:
    return 0.5 * sum(x0 * y1 - x1 * y0 for (x0, y0), (x1, y1) in zip(ring, ring[1:]))


def test_geojson_is_a_feature_collection_of_the_map(mapped) -> None:
    c, sid, doc = mapped
    gj = json.loads(_get(c, sid, "geojson").content)
    assert gj["type"] == "FeatureCollection" and gj["units"] == "m"
    kinds: dict[str, list[dict]] = {}
    for f in gj["features"]:
        assert f["type"] == "Feature" and set(f) >= {"geometry", "properties"}
        g = f["geometry"]
        if g["type"] == "Point":
            assert len(g["coordinates"]) == 2
        elif g["type"] == "LineString":
            assert len(g["coordinates"]) >= 2 and all(len(p) == 2 for p in g["coordinates"])
        else:
            assert g["type"] == "Polygon"
            for ring in g["coordinates"]:
                assert len(ring) >= 4 and ring[0] == ring[-1]
                assert _ring_area(ring) > 0  # RFC 7946: exterior rings counter-clockwise
        kinds.setdefault(f["properties"]["kind"], []).append(f)
    assert len(kinds["node"]) == len(doc["nodes"])
    for f, n in zip(kinds["node"], doc["nodes"]):
        assert f["geometry"]["coordinates"] == n["pose"][:2] and f["properties"]["region"] == n["region"]
    assert [f["properties"]["region"] for f in kinds["region"]] == [r["id"] for r in doc["regions"]]
    assert [f["properties"]["category"] for f in kinds["region"]] == [r["category"] for r in doc["regions"]]
    assert sorted(tuple(f["properties"]["regions"]) for f in kinds.get("region_edge", [])) == sorted(
        tuple(e) for e in doc["region_edges"]
    )
    tum = [[float(v) for v in line.split()[1:3]] for line in c.get(f"/api/sessions/{sid}/trajectory").text.splitlines()]
    line = np.array(kinds["trajectory"][0]["geometry"]["coordinates"])
    assert line.shape == (len(tum), 2) and np.allclose(line, tum, atol=1e-8)  # TUM text keeps 9 decimals


def test_occupancy_archive_loads_and_scan_endpoints_are_occupied(mapped, tour_records) -> None:
    c, sid, doc = mapped
    resolution = 0.1
    r = _get(c, sid, "occupancy", resolution=resolution)
    assert r.headers["content-disposition"] == f'attachment; filename="session-{sid}-map.tar.gz"'
    with tarfile.open(fileobj=io.BytesIO(r.content), mode="r:gz") as tar:
        assert sorted(tar.getnames()) == ["map/map.pgm", "map/map.yaml"]
        meta = yaml.safe_load(tar.extractfile("map/map.yaml").read())
        image = np.array(Image.open(io.BytesIO(tar.extractfile("map/" + meta["image"]).read())))
    assert meta["resolution"] == resolution and meta["mode"] == "trinary" and meta["negate"] == 0
    assert set(np.unique(image)) <= {0, 205, 254}
    h = image.shape[0]
    ox, oy = meta["origin"][:2]
    # Every returned beam of every node scan, at the node's exported pose: where map_server puts it.
    scans = {rec["t"]: event_from_record(rec, file="tour", line=i) for i, rec in enumerate(tour_records)
             if rec["type"] == "scan"}  # fmt: skip
    ends = []
    for n in doc["nodes"]:
        scan = scans[n["t"]]
        assert isinstance(scan, ScanEvent)
        laser = compose(np.array(n["pose"]), np.asarray(scan.laser_pose, dtype=float))
        hit = returned_beams(scan)
        a = laser[2] + scan.angles()[hit]
        ends.append(laser[:2] + np.column_stack([scan.ranges[hit] * np.cos(a), scan.ranges[hit] * np.sin(a)]))
    e = np.vstack(ends)
    col = np.floor((e[:, 0] - ox) / resolution).astype(int)
    row = h - 1 - np.floor((e[:, 1] - oy) / resolution).astype(int)
    occupied = image[row, col] == 0
    assert occupied.mean() > 0.9, f"{occupied.mean():.1%} of {len(e)} scan endpoints on occupied cells"
    # The same endpoints mirrored top-bottom mostly miss: the test can tell a flipped grid.
    assert (image[h - 1 - row, col] == 0).mean() < 0.5


def test_spark_dsg_json_loads_with_spark_dsg(mapped, tmp_path) -> None:
    import spark_dsg as dsg

    c, sid, doc = mapped
    r = _get(c, sid, "spark-dsg")
    path = tmp_path / "map.json"
    path.write_bytes(r.content)
    g = dsg.DynamicSceneGraph.load(str(path))
    places, rooms = g.get_layer(dsg.DsgLayers.PLACES), g.get_layer(dsg.DsgLayers.ROOMS)
    assert places.num_nodes() == len(doc["nodes"]) and rooms.num_nodes() == len(doc["regions"])
    for n in doc["nodes"]:
        node = g.get_node(dsg.NodeSymbol("p", n["id"]))
        assert np.allclose(node.attributes.position, [n["pose"][0], n["pose"][1], 0.0])
        assert node.get_parent() == dsg.NodeSymbol("R", n["region"]).value
    for reg in doc["regions"]:
        meta = g.get_node(dsg.NodeSymbol("R", reg["id"])).attributes.metadata.get()
        assert meta["category"] == pytest.approx(reg["category"]) and meta["nodes"] == reg["nodes"]
    for a, b in doc["region_edges"]:
        assert g.has_edge(dsg.NodeSymbol("R", a), dsg.NodeSymbol("R", b))
    assert g.metadata.get()["provenance"] == doc["provenance"]
