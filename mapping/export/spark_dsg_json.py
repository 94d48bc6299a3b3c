"""The semantic map as a Spark-DSG scene graph (MIT-SPARK's ``spark_dsg``), saved in its JSON form.

Layers (``spark_dsg.DsgLayers``): ``PLACES`` holds a node per topology node (symbol ``p<id>``, at ``(x, y, 0)``,
heading, time and region in its metadata), consecutive nodes joined; ``ROOMS`` a node per region (symbol
``R<id>``, at its nodes' centroid, named by its most likely label, ``semantic_label`` the index of its most
likely category in the ROOMS labelspace, both distributions in its metadata), joined as the map's region edges
and each the parent of its places. The graph's metadata carries the map's schema, frame and provenance.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from mapping.semantic_map import SemanticMap


def scene_graph(doc: SemanticMap):  # -> spark_dsg.DynamicSceneGraph (untyped extension module)
    """The :class:`spark_dsg.DynamicSceneGraph` of ``doc``."""
    import spark_dsg as dsg

    g = dsg.DynamicSceneGraph()
    categories = sorted({c for r in doc.regions for c in r.category})
    g.set_labelspace(dsg.Labelspace(dict(enumerate(categories))), dsg.DsgLayers.ROOMS)
    pos = {}
    for n in doc.nodes:
        attrs = dsg.PlaceNodeAttributes()
        pos[n.id] = np.array([n.pose[0], n.pose[1], 0.0])
        attrs.position = pos[n.id]
        attrs.name = f"node {n.id}"
        attrs.metadata.set({"t": n.t, "theta": n.pose[2], "region": n.region})
        g.add_node(dsg.DsgLayers.PLACES, dsg.NodeSymbol("p", n.id), attrs)
    for a, b in zip(doc.nodes, doc.nodes[1:]):
        g.insert_edge(dsg.NodeSymbol("p", a.id), dsg.NodeSymbol("p", b.id))
    for r in doc.regions:
        attrs = dsg.RoomNodeAttributes()
        attrs.position = np.mean([pos[i] for i in r.nodes], axis=0)
        top_cat = max(r.category, key=lambda k: r.category[k])
        attrs.name = max(r.labels, key=lambda k: r.labels[k]) if r.labels else top_cat
        attrs.semantic_label = categories.index(top_cat)
        attrs.metadata.set({"region": r.id, "category": r.category, "labels": r.labels, "nodes": list(r.nodes)})
        g.add_node(dsg.DsgLayers.ROOMS, dsg.NodeSymbol("R", r.id), attrs)
        for i in r.nodes:
            g.insert_edge(dsg.NodeSymbol("R", r.id), dsg.NodeSymbol("p", i))
    for a, b in doc.region_edges:
        g.insert_edge(dsg.NodeSymbol("R", a), dsg.NodeSymbol("R", b))
    g.metadata.set({"schema": doc.schema_, "frame": doc.frame, "provenance": doc.provenance.model_dump(mode="json")})
    return g


def spark_dsg_json(doc: SemanticMap) -> bytes:
    """The scene graph's JSON text as ``spark_dsg`` writes it (``DynamicSceneGraph.load`` reads it back)."""
    with tempfile.TemporaryDirectory(prefix="semmap-dsg-") as tmp:
        path = Path(tmp) / "map.json"  # the ".json" suffix selects spark_dsg's JSON writer
        scene_graph(doc).save(str(path), include_mesh=False)
        return path.read_bytes()
