"""2D g2o pose-graph files: ``VERTEX_SE2``, ``EDGE_SE2`` and ``FIX`` lines.

``VERTEX_SE2 id x y theta`` is an initial estimate; ``EDGE_SE2 i j dx dy dtheta I11 I12 I13 I22 I23 I33``
is the measurement of pose ``j`` in the frame of pose ``i`` with the upper triangle (row-major, order
x, y, θ) of its information matrix; ``FIX id ...`` holds poses fixed. Errors name ``file:line: field``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mapping.errors import InputError
from mapping.geometry import compose
from mapping.io.limits import bounded_lines

FloatArray = NDArray[np.float64]

_VERTEX_FIELDS = ("id", "x", "y", "theta")
_EDGE_FIELDS = ("i", "j", "dx", "dy", "dtheta", "I11", "I12", "I13", "I22", "I23", "I33")
_UPPER = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


@dataclass(frozen=True)
class G2OEdge:
    """Relative measurement of ``j`` in the frame of ``i`` with a symmetric ``(3, 3)`` information."""

    i: int
    j: int
    measurement: FloatArray
    information: FloatArray


@dataclass
class G2OGraph:
    """Vertices (initial estimates, possibly empty), edges in file order, and fixed vertex ids."""

    vertices: dict[int, FloatArray] = field(default_factory=dict)
    edges: list[G2OEdge] = field(default_factory=list)
    fixed: list[int] = field(default_factory=list)

    def ids(self) -> list[int]:
        """Every pose id named by a vertex or an edge, sorted."""
        s = set(self.vertices)
        for e in self.edges:
            s.add(e.i)
            s.add(e.j)
        return sorted(s)


def _int(tok: str, file: str, line: int, name: str) -> int:
    try:
        return int(tok)
    except ValueError:
        raise InputError(file, line, name, f"must be an integer, got {tok!r}") from None


def _float(tok: str, file: str, line: int, name: str) -> float:
    try:
        v = float(tok)
    except ValueError:
        raise InputError(file, line, name, f"must be a number, got {tok!r}") from None
    if not math.isfinite(v):
        raise InputError(file, line, name, f"must be finite, got {tok!r}")
    return v


def read_g2o(path: str | Path) -> G2OGraph:
    """Parse a 2D g2o file; raises :class:`InputError` naming file, line and field on bad input."""
    file = str(path)
    g = G2OGraph()
    with open(path, encoding="utf-8") as fh:
        for ln, raw in bounded_lines(fh, where=file):
            tok = raw.split()
            if not tok or tok[0].startswith("#"):
                continue
            tag, vals = tok[0], tok[1:]
            if tag == "VERTEX_SE2":
                if len(vals) != 4:
                    raise InputError(file, ln, tag, f"expected 4 values (id x y theta), got {len(vals)}")
                vid = _int(vals[0], file, ln, "id")
                if vid in g.vertices:
                    raise InputError(file, ln, "id", f"vertex {vid} defined twice")
                g.vertices[vid] = np.array([_float(v, file, ln, n) for v, n in zip(vals[1:], _VERTEX_FIELDS[1:])])
            elif tag == "EDGE_SE2":
                if len(vals) != 11:
                    raise InputError(file, ln, tag, f"expected 11 values (i j dx dy dtheta I11..I33), got {len(vals)}")
                i = _int(vals[0], file, ln, "i")
                j = _int(vals[1], file, ln, "j")
                if i == j:
                    raise InputError(file, ln, "j", f"edge from vertex {i} to itself")
                f = [_float(v, file, ln, n) for v, n in zip(vals[2:], _EDGE_FIELDS[2:])]
                info = np.zeros((3, 3))
                for (r, c), v in zip(_UPPER, f[3:]):
                    info[r, c] = info[c, r] = v
                if np.linalg.eigvalsh(info)[0] <= 0.0:
                    raise InputError(file, ln, "I11..I33", "information matrix is not positive definite")
                g.edges.append(G2OEdge(i=i, j=j, measurement=np.array(f[:3]), information=info))
            elif tag == "FIX":
                if not vals:
                    raise InputError(file, ln, "id", "missing")
                g.fixed.extend(_int(v, file, ln, "id") for v in vals)
            else:
                raise InputError(file, ln, "tag", f"unsupported record {tag!r} (2D only: VERTEX_SE2, EDGE_SE2, FIX)")
    return g


def write_g2o(path: str | Path, graph: G2OGraph) -> None:
    """Write vertices (sorted by id), edges and FIX lines; floats keep full precision (``repr``)."""
    lines: list[str] = []
    for vid in sorted(graph.vertices):
        x, y, th = (float(v) for v in graph.vertices[vid])
        lines.append(f"VERTEX_SE2 {vid} {x!r} {y!r} {th!r}")
    for e in graph.edges:
        m = " ".join(repr(float(v)) for v in e.measurement)
        info = " ".join(repr(float(e.information[r, c])) for r, c in _UPPER)
        lines.append(f"EDGE_SE2 {e.i} {e.j} {m} {info}")
    if graph.fixed:
        lines.append("FIX " + " ".join(str(v) for v in graph.fixed))
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


def initial_from_odometry(graph: G2OGraph) -> dict[int, FloatArray]:
    """Initial poses: the file's vertices where given, else composed along the chain edges ``i → i+1``.

    For files such as CSAIL and M3500 that carry no ``VERTEX_SE2`` lines. The first id sits at the origin.
    """
    ids = graph.ids()
    if not ids:
        return {}
    if all(i in graph.vertices for i in ids):
        return {i: graph.vertices[i].copy() for i in ids}
    chain = {e.i: e for e in graph.edges if e.j == e.i + 1}
    out: dict[int, FloatArray] = {ids[0]: graph.vertices.get(ids[0], np.zeros(3)).copy()}
    prev = ids[0]
    for vid in ids[1:]:
        if vid in graph.vertices:
            out[vid] = graph.vertices[vid].copy()
        elif vid - 1 == prev and prev in chain:
            out[vid] = compose(out[prev], chain[prev].measurement)
        else:
            out[vid] = out[prev].copy()  # no odometry edge: start at the previous pose
        prev = vid
    return out
