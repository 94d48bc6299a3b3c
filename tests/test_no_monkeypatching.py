"""The library does not bend to its instrumentation: no benchmark replaces an attribute of a library module or
class (they watch the mapper through mapping.trace instead), and no library module reads a test hook from the
environment. Both by reading the source (AST), so a new offender fails here with its file and line."""

from __future__ import annotations

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
LIBRARIES = ("mapping", "server")
# Whose attributes no benchmark may replace: the library's, and another benchmark module's (a wrapper that swaps a
# benchmark's globals is the same habit one level up).
PATCH_TARGETS = (*LIBRARIES, "benchmarks")

# Benchmarks not yet off the habit (none now); the test fails when one listed no longer needs its entry.
PENDING: set[str] = set()

# Environment variables library modules may read: where the data is, the Dask scheduler (docs/scale-out.md), and
# PYTHONPATH, passed on to the region-match worker process (mapping/filter/match_workers.py).
LIBRARY_ENV = {"SEMMAP_DATA", "SEMMAP_SCHEDULER", "PYTHONPATH"}
# No file is excluded: the replay's test-only delay became Settings.log_batch_pause_seconds.
ENV_EXCLUDED: set[str] = set()


def _library_names(tree: ast.Module) -> set[str]:
    """Names a module binds to library or benchmark modules, classes or functions (``import mapping.x as y``,
    ``from mapping.x import Y``, ``import mapping.x``; ``PATCH_TARGETS``)."""
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] in PATCH_TARGETS:
                    names.add(a.asname or a.name.split(".")[0])
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] in PATCH_TARGETS:
            names.update(a.asname or a.name for a in node.names)
    return names


def _root(expr: ast.expr) -> str | None:
    while isinstance(expr, ast.Attribute):
        expr = expr.value
    return expr.id if isinstance(expr, ast.Name) else None


def _targets(node: ast.AST) -> list[ast.expr]:
    if isinstance(node, ast.Assign):
        out: list[ast.expr] = []
        for t in node.targets:
            out.extend(t.elts if isinstance(t, (ast.Tuple, ast.List)) else [t])
        return out
    if isinstance(node, (ast.AugAssign, ast.AnnAssign)):
        return [node.target]
    return []


def library_assignments(source: str, name: str) -> list[str]:
    """``name:line: target`` for every assignment to, or setattr/delattr on, an attribute of a library name."""
    tree = ast.parse(source, filename=name)
    lib = _library_names(tree)
    found = []
    for node in ast.walk(tree):
        for t in _targets(node):
            if isinstance(t, ast.Attribute) and _root(t) in lib:
                found.append(f"{name}:{t.lineno}: {ast.unparse(t)} = ...")
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in ("setattr", "delattr"):
            if node.args and _root(node.args[0]) in lib:
                found.append(f"{name}:{node.lineno}: {ast.unparse(node)}")
    return found


def test_no_benchmark_assigns_to_a_library_attribute() -> None:
    scripts = sorted((REPO / "benchmarks").rglob("*.py"))
    assert len(scripts) > 20
    found = {name: library_assignments(p.read_text(), name) for p in scripts for name in [str(p.relative_to(REPO))]}
    offenders = [line for name, lines in found.items() if name not in PENDING for line in lines]
    assert offenders == [], "benchmarks replacing library attributes (observe the mapper, mapping/trace.py):\n" + \
        "\n".join(offenders)
    assert all(found.get(name) for name in PENDING), "a PENDING benchmark no longer patches the library: drop it"


def test_the_scan_finds_what_the_diagnostics_used_to_do() -> None:
    """The forms the old diagnostics used: a module global toggled, a method and a module function replaced."""
    source = (
        "import mapping.language.grounding as grounding\n"
        "import mapping.semantic_graph\n"
        "from mapping.filter.particle import Particle\n"
        "p = Particle(id=0)\n"
        "grounding.DEDUPE_GROUNDING = False\n"
        "Particle.copy, x = None, 1\n"
        "mapping.semantic_graph.sample_edges = None\n"
        "setattr(grounding, 'ground_clause', None)\n"
        "p.id = 3\n"  # an instance the script made: its own business
        "import benchmarks.mapping.consecutive_audit as audit\n"
        "audit.NodeStore = None\n"  # another benchmark's global swapped
    )
    got = library_assignments(source, "probe.py")
    assert sorted(int(line.split(":")[1]) for line in got) == [5, 6, 7, 8, 11]
    assert got[0] == "probe.py:5: grounding.DEDUPE_GROUNDING = ..."


def _env_reads(tree: ast.Module) -> list[tuple[int, str | None]]:
    """(line, variable name) of each ``os.environ.get/[]``, ``os.getenv``: an f-string's name with ``{}`` for its
    fields (``SEMMAP_{}``), None when it is computed otherwise."""
    consts = {t.id: n.value.value for n in tree.body if isinstance(n, ast.Assign) and isinstance(n.value, ast.Constant)
              for t in n.targets if isinstance(t, ast.Name) and isinstance(n.value.value, str)}

    def name(arg: ast.expr) -> str | None:
        if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
            return arg.value
        if isinstance(arg, ast.JoinedStr):
            return "".join(v.value if isinstance(v, ast.Constant) else "{}" for v in arg.values)
        return consts.get(arg.id) if isinstance(arg, ast.Name) else None

    def is_environ(e: ast.expr) -> bool:
        return (isinstance(e, ast.Attribute) and e.attr == "environ") or (isinstance(e, ast.Name) and e.id == "environ")

    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Subscript) and is_environ(node.value):
            out.append((node.lineno, name(node.slice)))
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.args:
            f = node.func
            if (f.attr == "get" and is_environ(f.value)) or (f.attr == "getenv" and _root(f) == "os"):
                out.append((node.lineno, name(node.args[0])))
    return out


def test_no_library_module_reads_a_test_hook_from_the_environment() -> None:
    bad = []
    for package in LIBRARIES:
        for path in sorted((REPO / package).rglob("*.py")):
            rel = str(path.relative_to(REPO))
            if rel in ENV_EXCLUDED:
                continue
            for line, var in _env_reads(ast.parse(path.read_text())):
                # mapping/: only the documented variables; server/: its settings (SEMMAP_*), never a test hook
                if package == "mapping" and var not in LIBRARY_ENV or var is None or "TEST" in var.upper():
                    bad.append(f"{rel}:{line}: reads {var or 'a computed name'}")
    assert bad == []
