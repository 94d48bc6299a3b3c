"""``semmap demo`` (the README's first command, via scripts/demo.sh): serves a demo session and prints the page URL."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import time

import httpx
from service_helpers import ROOT, free_port


def test_demo_prints_a_working_tour_page_url(tmp_path) -> None:
    port = free_port()
    proc = subprocess.Popen(
        [sys.executable, "-m", "mapping.cli", "demo", "--port", str(port), "--data", str(tmp_path / "demo"),
         "--rooms", "1", "--speed", "0"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        url = None
        deadline = time.monotonic() + 90
        assert proc.stdout is not None
        while url is None and time.monotonic() < deadline:
            line = proc.stdout.readline()
            if m := re.search(r"Open the tour page:\s+(\S+)", line):
                url = m.group(1)
        assert url is not None, "no URL printed"
        m = re.fullmatch(rf"http://127\.0\.0\.1:{port}/\?session=(\w+)#token=(\S+)", url)
        assert m is not None, url
        session, token = m.groups()
        assert httpx.get(url.split("#")[0]).status_code == 200
        c = httpx.Client(base_url=f"http://127.0.0.1:{port}", headers={"Authorization": f"Bearer {token}"})
        for _ in range(300):
            info = c.get(f"/api/sessions/{session}").json()
            if info["state"] == "finished":
                break
            time.sleep(0.1)
        assert info["state"] == "finished" and info["nodes"] > 0 and info["name"] == "demo tour"
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=20)
