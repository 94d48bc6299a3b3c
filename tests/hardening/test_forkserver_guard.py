"""server.forkserver_guard: the forkserver and what it forks end with the process that started it (Linux).

A small parent script (not the whole server) starts the server's forkserver context, a child that would
otherwise sleep for ten minutes, and a process-pool worker blocked on its queue; it is then killed -9.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import psutil
import pytest

from tests.hardening.conftest import ROOT

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="parent-death signals are Linux's")

PARENT = """
import json, sys, time
from concurrent.futures import ProcessPoolExecutor
import psutil
from server.mapper_host import forkserver_context
from tests.hardening.test_forkserver_guard import forks_a_grandchild

ctx = forkserver_context()
sleeper = ctx.Process(target=time.sleep, args=(600,), daemon=False)
sleeper.start()
pool = ProcessPoolExecutor(max_workers=1, mp_context=ctx)
assert pool.submit(forks_a_grandchild).result() == 0
pool.submit(time.sleep, 600)
time.sleep(0.5)
print(json.dumps([p.pid for p in psutil.Process().children(recursive=True)]), flush=True)
time.sleep(600)
"""


def forks_a_grandchild() -> int:
    """In a forkserver child: fork once more; the grandchild must not be mistaken for the forkserver's child."""
    pid = os.fork()
    if pid == 0:
        os._exit(0)
    return os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])


def _alive(pids: list[int]) -> list[int]:
    out = []
    for p in pids:
        try:
            if psutil.Process(p).status() != psutil.STATUS_ZOMBIE:
                out.append(p)
        except psutil.NoSuchProcess:
            pass
    return out


def test_kill9_of_the_parent_ends_the_forkserver_its_children_and_the_resource_tracker() -> None:
    parent = subprocess.Popen([sys.executable, "-c", PARENT], cwd=ROOT, stdout=subprocess.PIPE, text=True)
    children: list[int] = []
    try:
        line = parent.stdout.readline() if parent.stdout else ""
        assert line, "the parent script printed no children (it failed before the kill)"
        children = json.loads(line)
        names = [" ".join(psutil.Process(p).cmdline()) for p in children]
        # forkserver, resource tracker, the sleeper, the pool worker: all four are there before the kill
        assert len(children) >= 4, names
        assert sum("multiprocessing.forkserver" in n for n in names) >= 3, names
        assert any("resource_tracker" in n for n in names), names
        parent.send_signal(signal.SIGKILL)
        parent.wait(timeout=10)
        time.sleep(2)
        left = _alive(children)
        assert not left, f"{left} outlived their kill -9'd parent by 2 s"
    finally:
        parent.kill()
        parent.wait()
        for p in _alive(children):
            psutil.Process(p).kill()


def test_importing_the_guard_outside_a_forkserver_changes_nothing() -> None:
    import server.forkserver_guard as guard

    assert guard._forkserver_pid is None and guard._server_pidfd is None
    assert not [t for t in threading.enumerate() if t.name == "semmap-server-watch"]
