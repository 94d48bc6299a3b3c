"""``semmap demo`` (the README's first command, via scripts/demo.sh): serves a demo session, prints the page URL,
then the mapping's progress and where the map is, without uvicorn's access lines."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import threading
import time

import httpx
from service_helpers import ROOT, free_port


def _wait_for(lines: list[str], pattern: str, *, timeout_s: float) -> re.Match[str] | None:
    """The first match of ``pattern`` in the output collected so far, polling up to ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        for line in list(lines):
            if m := re.search(pattern, line):
                return m
        time.sleep(0.1)
    return None


def test_demo_prints_a_working_tour_page_url_progress_and_the_map(tmp_path) -> None:
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "mapping.cli", "demo", "--port", str(port), "--data", str(tmp_path / "demo"),
         "--rooms", "1", "--speed", "0"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    lines: list[str] = []
    assert proc.stdout is not None
    reader = threading.Thread(target=lambda: lines.extend(iter(proc.stdout.readline, "")), daemon=True)  # type: ignore[union-attr]
    reader.start()
    try:
        m = _wait_for(lines, r"Open the tour page:\s+(\S+)", timeout_s=120)
        assert m is not None, "no URL printed:\n" + "".join(lines)
        url = m.group(1)
        m = re.fullmatch(rf"http://127\.0\.0\.1:{port}/\?session=(\w+)#token=(\S+)", url)
        assert m is not None, url
        session, token = m.groups()
        assert httpx.get(url.split("#")[0]).status_code == 200
        c = httpx.Client(base_url=f"http://127.0.0.1:{port}", headers={"Authorization": f"Bearer {token}"}, timeout=120)
        for _ in range(600):
            info = c.get(f"/api/sessions/{session}").json()
            if info["state"] == "finished":
                break
            time.sleep(0.2)
        assert info["state"] == "finished" and info["nodes"] > 0 and info["name"] == "demo tour"
        # Then the terminal says what was mapped and where the map is.
        done = _wait_for(lines, r"semmap demo: mapped (\d+) nodes into (\d+) regions", timeout_s=120)
        assert done is not None, "".join(lines)
        assert (int(done.group(1)), int(done.group(2))) == (info["nodes"], info["regions"])
        where = _wait_for(lines, r"The map: (\S+)", timeout_s=30)
        assert where is not None and where.group(1) == f"http://127.0.0.1:{port}/api/sessions/{session}/map"
        assert "mapping the demo tour" in "".join(lines)  # the progress bar's final state
        # Access logs are off by default: the URL does not scroll away under request lines.
        assert not [x for x in lines if re.search(r'"(GET|POST) /api/\S+ HTTP/1\.1" \d{3}', x)], "".join(lines)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=30)
