"""2D g2o reader/writer: round trip, errors naming file:line: field, and the real benchmark files."""

from __future__ import annotations

import numpy as np
import pytest

from mapping.errors import InputError
from mapping.io.g2o import G2OEdge, G2OGraph, initial_from_odometry, read_g2o, write_g2o


def test_round_trip_is_exact(tmp_path):
    rng = np.random.default_rng(3)
    g = G2OGraph()
    for i in range(5):
        g.vertices[i] = rng.normal(size=3)
    for i in range(4):
        a = rng.normal(size=(3, 3))
        g.edges.append(G2OEdge(i, i + 1, rng.normal(size=3), a @ a.T + np.eye(3)))
    g.fixed = [0]
    p = tmp_path / "g.g2o"
    write_g2o(p, g)
    back = read_g2o(p)
    assert back.fixed == [0]
    for i in g.vertices:
        assert np.array_equal(back.vertices[i], g.vertices[i])
    for e, f in zip(g.edges, back.edges):
        assert (e.i, e.j) == (f.i, f.j)
        assert np.array_equal(e.measurement, f.measurement)
        assert np.array_equal(e.information, f.information)


@pytest.mark.parametrize(
    ("line", "message"),
    [
        ("EDGE_SE2 0 1 1 0 0 1 0 0 1 0", "bad.g2o:2: EDGE_SE2: expected 11 values"),
        ("EDGE_SE2 0 x 1 0 0 1 0 0 1 0 1", "bad.g2o:2: j: must be an integer, got 'x'"),
        ("EDGE_SE2 0 1 1 nan 0 1 0 0 1 0 1", "bad.g2o:2: dy: must be finite"),
        ("EDGE_SE2 0 1 1 0 0 1 0 0 -1 0 1", "bad.g2o:2: I11..I33: information matrix is not positive definite"),
        ("VERTEX_SE2 0 1 2 3", "bad.g2o:2: id: vertex 0 defined twice"),
        ("VERTEX_SE2 1 1 two 3", "bad.g2o:2: y: must be a number, got 'two'"),
        ("VERTEX_SE3:QUAT 1 0 0 0 0 0 0 1", "bad.g2o:2: tag: unsupported record 'VERTEX_SE3:QUAT'"),
    ],
)
def test_errors_name_file_line_field(tmp_path, line, message):
    p = tmp_path / "bad.g2o"
    p.write_text("VERTEX_SE2 0 0 0 0\n" + line + "\n")
    with pytest.raises(InputError) as exc:
        read_g2o(p)
    assert str(exc.value).startswith(str(tmp_path / message.split(":")[0]) + ":" + message.split(":", 1)[1])


def test_initial_from_odometry_composes_chain(tmp_path):
    p = tmp_path / "chain.g2o"
    p.write_text(
        "EDGE_SE2 0 1 1 0 1.5707963267948966 1 0 0 1 0 1\n"
        "EDGE_SE2 1 2 1 0 0 1 0 0 1 0 1\n"
        "EDGE_SE2 0 2 1 1 1.5707963267948966 1 0 0 1 0 1\n"
    )
    init = initial_from_odometry(read_g2o(p))
    assert np.allclose(init[2], [1.0, 1.0, np.pi / 2])


@pytest.mark.realdata
def test_reads_the_se_sync_files(shared_data):
    d = shared_data / "pose_graphs_2d" / "se_sync"
    intel = read_g2o(d / "intel.g2o")
    csail = read_g2o(d / "CSAIL.g2o")
    assert len(intel.vertices) == 1728 and len(intel.edges) == 2512
    assert len(csail.vertices) == 0 and len(csail.edges) == 1172 and len(csail.ids()) == 1045
    assert np.allclose(csail.edges[0].information[:2, :2], [[3533.219465, 13825.498244], [13825.498244, 54832.844537]])
