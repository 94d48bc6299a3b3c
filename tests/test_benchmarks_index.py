"""benchmarks/README.md indexes every benchmark script, every result file it names exists, the scripts run as
``python -m benchmarks.<area>.<name>`` without editing ``sys.path``, and result files record what made them."""

from __future__ import annotations

import datetime as dt
import json
import re
import subprocess
from pathlib import Path

from benchmarks.provenance import read_results, write_results

REPO = Path(__file__).resolve().parents[1]
BENCH = REPO / "benchmarks"
README = BENCH / "README.md"

#: Scripts still at their flat path, indexed under the path they move to (remove an entry when its file moves).
PENDING: dict[str, str] = {}


def _scripts() -> list[str]:
    """Repo-relative paths of the benchmark scripts (a ``__main__`` block; not ``__init__`` or helpers)."""
    return sorted(str(p.relative_to(REPO)) for p in BENCH.rglob("*.py")
                  if p.name != "__init__.py" and 'if __name__ == "__main__":' in p.read_text())


def _indexed_path(script: str) -> str:
    return PENDING.get(script, script)


def test_readme_indexes_every_benchmark_with_its_command() -> None:
    text = README.read_text()
    scripts = _scripts()
    assert len(scripts) >= 30
    missing = [s for s in scripts if f"`{_indexed_path(s)}`" not in text]
    assert not missing, f"benchmarks/README.md does not index: {missing}"
    no_command = [s for s in scripts
                  if f"python -m {_indexed_path(s)[:-3].replace('/', '.')}" not in text]
    assert not no_command, f"benchmarks/README.md gives no `python -m` command for: {no_command}"


def _named_results(text: str) -> list[str]:
    """Every ``results/...`` file the README names, brace sets ``{md,json}`` expanded (globs kept)."""
    names = []
    for token in re.findall(r"`(?:results/)?([\w.*-]+\.(?:md|json|png|\{md,json\}))`", text):
        stem, _, ext = token.rpartition(".")
        exts = ext.strip("{}").split(",")
        names += [f"{stem}.{e}" for e in exts]
    return names


def test_every_result_file_the_readme_names_exists() -> None:
    names = [n for n in _named_results(README.read_text()) if n not in {"README.md", "provenance.md", "semantic_model.json"}]
    assert len(names) >= 60
    results = BENCH / "results"
    absent = [n for n in names if not list(results.glob(n)) and not (results / "notes" / n).exists()]
    assert not absent, f"benchmarks/README.md names result files that do not exist: {absent}"


def test_benchmarks_do_not_edit_sys_path_or_hard_code_data_paths() -> None:
    offenders = []
    for script in (p for p in BENCH.rglob("*.py") if str(p.relative_to(REPO)) not in PENDING):
        text = script.read_text()
        if re.search(r"sys\.path\.(insert|append)", text):
            offenders.append(f"{script.relative_to(REPO)}: edits sys.path")
        if re.search(r"""["'](/work|/home|/data|/mnt)/""", text) or '"shared" / "data"' in text:
            offenders.append(f"{script.relative_to(REPO)}: a data path not from benchmarks.data.data_root()")
    assert not offenders, offenders


def test_write_results_records_command_commit_and_date(tmp_path: Path) -> None:
    argv = [str(BENCH / "mapping" / "speed.py"), "--particles", "10", "--out", "x y"]
    rows = [{"particles": 10, "ms_per_node_median": 14.7}]
    write_results(tmp_path / "speed.json", rows, argv)
    doc = json.loads((tmp_path / "speed.json").read_text())
    prov = doc["provenance"]
    assert prov["command"] == "python -m benchmarks.mapping.speed --particles 10 --out 'x y'"
    head = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True, text=True,
                          check=True).stdout.strip()
    assert head.startswith(prov["commit"].removesuffix("-dirty"))
    assert dt.datetime.fromisoformat(prov["date"]).tzinfo is not None
    assert doc["results"] == rows and read_results(tmp_path / "speed.json") == rows

    write_results(tmp_path / "speed.md", "# Speed\n\n| a |\n|---|\n", argv)
    lines = (tmp_path / "speed.md").read_text().splitlines()
    assert lines[0] == "# Speed" and lines[2].startswith("_Made by `python -m benchmarks.mapping.speed --particles 10")
    assert f"at commit `{prov['commit']}`" in lines[2] and lines[4] == "| a |"
