"""A wheel built from the checkout, installed into a fresh venv, serves the tour page (not only an editable install).

The wheel is built (``pip wheel --no-deps``, through pip's configured index for the build backend) from a copy of
the files it is made of, so no ``build/`` folder is left in, or read from, the checkout. It is installed with
``--no-deps`` into a new venv (no system site packages); the shared venv's site-packages is appended to that
venv's path by a ``.pth`` line, which adds the folder but runs none of its ``.pth`` files, so its editable-install
finder never loads. The server runs from a folder outside the checkout with ``PYTHONPATH`` unset, and the test
checks that ``server`` and ``mapping`` are imported from the new venv before it loads the page.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import sys
import sysconfig
import time
import venv
import zipfile
from pathlib import Path

import httpx
import pytest

from tests.server.service_helpers import ROOT, free_port

pytestmark = pytest.mark.slow

BUILD_INPUTS = ["pyproject.toml", "setup.py", "MANIFEST.in", "README.md", "LICENSE", "mapping", "server", "web"]


def _run(cmd: list[str], *, cwd: Path, env: dict[str, str], timeout: float = 600) -> str:
    r = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert r.returncode == 0, f"{' '.join(cmd)} exited {r.returncode}:\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return r.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, str], Path]:
    """(venv, environment to run it with, a working folder outside the checkout)."""
    tmp = tmp_path_factory.mktemp("wheel")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}
    src = tmp / "src"
    src.mkdir()
    for name in BUILD_INPUTS:
        path = ROOT / name
        if not path.exists():  # a file the build does not need (the wheel's contents are checked below)
            continue
        if path.is_dir():
            shutil.copytree(path, src / name, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(path, src / name)
    dist = tmp / "dist"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-cache-dir", "-q", "-w", str(dist), str(src)],
         cwd=tmp, env=env)  # fmt: skip
    (wheel,) = dist.glob("semmap-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    for page in sorted(p.name for p in (ROOT / "web").iterdir() if p.is_file()):
        assert f"server/web/{page}" in names, f"the wheel lacks the tour page's {page}: {sorted(names)[:20]}..."

    env_dir = tmp / "venv"
    venv.EnvBuilder(with_pip=True, symlinks=True).create(env_dir)
    python = env_dir / "bin" / "python"
    site = Path(_run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                     cwd=tmp, env=env).strip())  # fmt: skip
    # The project's dependencies, from the venv running this test (a plain path entry: its .pth files stay unread).
    (site / "zz_semmap_test_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    _run([str(python), "-m", "pip", "install", "--no-deps", "--no-index", "-q", str(wheel)], cwd=tmp, env=env)
    return env_dir, env, tmp


def test_the_wheel_not_the_checkout_is_imported(installed: tuple[Path, dict[str, str], Path]) -> None:
    env_dir, env, cwd = installed
    probe = ("import sys, server, mapping, server.settings as s; "
             "print(server.__file__); print(mapping.__file__); print(s.DEFAULT_WEB_DIR); "
             "print(any('editable' in m for m in sys.modules))")  # fmt: skip
    server_file, mapping_file, web_dir, editable = _run([str(env_dir / "bin" / "python"), "-c", probe], cwd=cwd,
                                                        env=env).split("\n")[:4]  # fmt: skip
    for f in (server_file, mapping_file, web_dir):
        assert Path(f).resolve().is_relative_to(env_dir.resolve()), f"{f} is not in the new venv {env_dir}"
    assert editable == "False", "the editable install's finder was loaded"


def test_the_installed_server_serves_the_tour_page(installed: tuple[Path, dict[str, str], Path]) -> None:
    env_dir, env, cwd = installed
    port = free_port()
    base = f"http://127.0.0.1:{port}"
    log = cwd / f"serve-{port}.log"
    with log.open("w") as out:
        proc = subprocess.Popen(
            [str(env_dir / "bin" / "semmap"), "serve", "--host", "127.0.0.1", "--port", str(port),
             "--data", str(cwd / "data"), "--no-viewer"],
            cwd=cwd, env={**env, "SEMMAP_TOKEN": "wheel-test-token-0123"}, stdout=out, stderr=subprocess.STDOUT,
        )  # fmt: skip
    try:
        deadline = time.monotonic() + 120
        while True:
            assert proc.poll() is None, f"semmap serve exited {proc.returncode}: {log.read_text()[-3000:]}"
            try:
                if httpx.get(base + "/api/health", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                pass
            assert time.monotonic() < deadline, "semmap serve did not answer: " + log.read_text()[-3000:]
            time.sleep(0.2)
        page = httpx.get(base + "/", timeout=60)
        assert page.status_code == 200, page.text
        assert page.headers["content-type"].startswith("text/html")
        assert page.text == (ROOT / "web" / "index.html").read_text()
        assets = re.findall(r'(?:src|href)="/static/([^"]+)"', page.text)
        assert {a.rsplit(".", 1)[-1] for a in assets} >= {"js", "css"}, assets
        for name in assets:
            r = httpx.get(f"{base}/static/{name}", timeout=60)
            assert r.status_code == 200, (name, r.text)
            assert r.content == (ROOT / "web" / name).read_bytes(), name
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
