"""The server reads the map through the mapper's snapshot only (issue 17, the read model).

Every ``server/*.py`` and ``server/routes/*.py`` is parsed with ``ast``: it imports from ``mapping`` only the public
modules below, only ``server/mapper_host.py`` (which holds the mapper) imports the mapper class, and no server
module touches a particle's, topology's, semantic layer's or the mapper's internals by attribute name.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SERVER = sorted([*(ROOT / "server").glob("*.py"), *(ROOT / "server" / "routes").glob("*.py")])

#: mapping modules a server module may import: the read model, the exporters reading it, the contracts and the
#: shared vocabulary (config, errors, events, SE(2) geometry).
ALLOWED_MODULES = frozenset({
    "mapping", "mapping.snapshot", "mapping.map_export", "mapping.semantic_map",
    "mapping.config", "mapping.errors", "mapping.events", "mapping.geometry",
    "mapping.config_profiles",  # the config's named profiles (a session's "profile")
    "mapping.odometry_delay",  # a log job estimates a profile's auto delay from the upload, as map_path does
    "mapping.language",  # the package's exports only (the parser), not its grounding modules
    "mapping.semantics.scene_classifier",  # the model-file loader: a bad --camera-model stops the server at start
    "mapping.uncertainty", "mapping.language.questions",  # queries over all particles (issue 20), their questions
    "mapping.corrections",  # ReplayNeeded: the mapper host restarts its mapper on an applied correction's undo
    "mapping.language.spoken_corrections",  # the chat's phrasing of a correction ("no, this is the lab")
})  # fmt: skip
#: packages a server module may import anything from: readers and limits, the writers of exported maps, and the
#: pipelines beside the mapper.
ALLOWED_PACKAGES = ("mapping.io", "mapping.urban", "mapping.batch", "mapping.simulation", "mapping.export")
#: the mapper class, by the module that defines it, and the one server module that may hold a mapper.
MAPPER_CLASS = ("mapping.semantic_graph", "SemanticGraphMapper")
MAPPER_HOST = "server/mapper_host.py"
#: attributes of the mapper, its particles, their topology and semantic layer, and the shared evidence, that the
#: snapshot does not expose under the same name: a server module naming one reaches past the snapshot.
INTERNAL_ATTRIBUTES = frozenset({
    "est", "topology", "semantics", "members", "cumulative", "evidence", "ml_particle", "adjacency", "accepted",
    "category_distribution", "label_distribution", "scan_relatives", "scan_node", "scan_registered", "narration",
    "closures_refuted", "displaced",
})  # fmt: skip


def _is_module(dotted: str) -> bool:
    path = ROOT.joinpath(*dotted.split("."))
    return path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()


def _allowed_module(module: str) -> bool:
    return module in ALLOWED_MODULES or any(module == p or module.startswith(p + ".") for p in ALLOWED_PACKAGES)


def _imports(node: ast.AST) -> list[tuple[str, str | None]]:
    """(module, name imported from it or None) for an import statement; ``from mapping import io`` is module
    ``mapping.io``."""
    if isinstance(node, ast.Import):
        return [(a.name, None) for a in node.names]
    if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
        subs = [(f"{node.module}.{a.name}", a.name) for a in node.names]
        return [(sub, None) if _is_module(sub) else (node.module, name) for sub, name in subs]
    return []


def _problems(node: ast.AST, name: str) -> list[str]:
    out = []
    for module, what in _imports(node):
        if module.split(".")[0] != "mapping":
            continue
        label = module if what is None else f"{module}.{what}"
        if (module, what) == MAPPER_CLASS:
            if name != MAPPER_HOST:
                out.append(f"imports the mapper class {label} (only {MAPPER_HOST} holds a mapper; views read its "
                           "snapshot)")
        elif not _allowed_module(module):
            out.append(f"imports {label} (not a public mapping module for the server)")
    if isinstance(node, ast.Attribute) and node.attr in INTERNAL_ATTRIBUTES:
        out.append(f"reads .{node.attr} (a mapper internal; read mapping.snapshot)")
    if (isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("getattr", "setattr")
            and len(node.args) >= 2 and isinstance(node.args[1], ast.Constant)
            and node.args[1].value in INTERNAL_ATTRIBUTES):  # fmt: skip
        out.append(f"{node.func.id}(…, {node.args[1].value!r}) (a mapper internal)")
    return out


def violations(source: str, name: str) -> list[str]:
    """``<name>:<line>: <what>`` for every import of a mapping module outside the allowed list, every import of
    the mapper class outside :data:`MAPPER_HOST`, and every use of an internal attribute, in reading order."""
    found = []
    for node in ast.walk(ast.parse(source, filename=name)):
        for problem in _problems(node, name):
            where = (node.lineno, node.col_offset, node.end_col_offset or 0)  # type: ignore[attr-defined]
            found.append((where, f"{name}:{where[0]}: {problem}"))
    return [msg for _, msg in sorted(found)]


def test_the_checker_catches_what_it_is_for() -> None:
    bad = (
        "from mapping.semantic_graph import SemanticGraphMapper\n"
        "from mapping.filter.topology import Topology\n"
        "import mapping.filter.particle\n"
        "from mapping import filter, __version__\n"
        "from mapping.snapshot import MapSnapshot\n"
        "from mapping.io.tum import format_tum_line\n"
        "def f(m):\n"
        "    return m.ml_particle().topology.members, getattr(m, 'est'), m.snapshot().ml.poses\n"
    )
    assert violations(bad, "server/x.py") == [
        "server/x.py:1: imports the mapper class mapping.semantic_graph.SemanticGraphMapper (only "
        "server/mapper_host.py holds a mapper; views read its snapshot)",
        "server/x.py:2: imports mapping.filter.topology.Topology (not a public mapping module for the server)",
        "server/x.py:3: imports mapping.filter.particle (not a public mapping module for the server)",
        "server/x.py:4: imports mapping.filter (not a public mapping module for the server)",
        "server/x.py:8: reads .ml_particle (a mapper internal; read mapping.snapshot)",
        "server/x.py:8: reads .topology (a mapper internal; read mapping.snapshot)",
        "server/x.py:8: reads .members (a mapper internal; read mapping.snapshot)",
        "server/x.py:8: getattr(…, 'est') (a mapper internal)",
    ]
    assert violations("from mapping.semantic_graph import SemanticGraphMapper\n", MAPPER_HOST) == []


@pytest.mark.parametrize("path", SERVER, ids=lambda p: str(p.relative_to(ROOT)))
def test_server_module_reads_only_the_snapshot(path: Path) -> None:
    name = str(path.relative_to(ROOT))
    found = violations(path.read_text(), name)
    assert not found, "\n".join(found)


def test_every_server_module_is_checked() -> None:
    names = {str(p.relative_to(ROOT)) for p in SERVER}
    assert {"server/views.py", "server/scene.py", "server/viewer.py", "server/mapper_host.py",
            "server/routes/session_views.py"} <= names  # fmt: skip
