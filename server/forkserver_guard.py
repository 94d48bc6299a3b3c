"""Ties the server's multiprocessing forkserver, and every process it forks, to the server's life (Linux).

Imported only as the *first* preload of the forkserver (:func:`server.mapper_host.forkserver_context`);
importing it anywhere else does nothing.

Why it is needed: after ``kill -9`` of the server, multiprocessing's own clean-up never starts.
The forkserver only exits when its "alive" pipe reaches EOF, but every process it forks (the community
job's pool workers, the session mappers) holds a write end of that pipe, and the pool workers block on
their call queue, whose write end they hold themselves. Their parent is the forkserver, not the server,
so a parent-death signal asked for by a worker never fires either. The resource tracker exits when the
last holder of its pipe is gone, i.e. never. Measured: all four processes still alive 6 s after the kill.

What this module does instead:

1. in the forkserver, a daemon thread waits on a pidfd of the server (a poll of ``getppid`` where there
   are no pidfds) and ends the forkserver the moment the server is gone;
2. in every child the forkserver forks, ``prctl(PR_SET_PDEATHSIG, SIGKILL)``, so the child dies with the
   forkserver; a child whose forkserver died before the prctl sees a new parent and exits at once;
3. the resource tracker then reads EOF (no process holds its pipe any more) and exits by itself.

None of these processes holds the server's listening socket: the forkserver and the resource tracker are
started by exec with only their own pipes, and the forkserver's children are forked from the forkserver.
"""

from __future__ import annotations

import os
import signal
import sys
import threading

_PR_SET_PDEATHSIG = 1
_POLL_S = 0.2


def _in_forkserver() -> bool:
    """True only while ``multiprocessing.forkserver.main`` imports its preloads."""
    frame = sys._getframe(1)
    while frame is not None:
        if frame.f_code.co_name == "main" and frame.f_globals.get("__name__") == "multiprocessing.forkserver":
            return True
        frame = frame.f_back
    return False


def set_parent_death_signal(sig: int) -> bool:
    """Ask Linux to send ``sig`` to this process when its parent (the thread that forked it) exits."""
    if not sys.platform.startswith("linux"):
        return False
    import ctypes

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return bool(libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0)
    except (OSError, AttributeError):
        return False


def _wait_for_exit(pid: int, pidfd: int | None) -> None:
    if pidfd is not None:
        import select

        watch = select.poll()
        watch.register(pidfd, select.POLLIN)
        while not watch.poll():  # a pidfd becomes readable when its process has exited
            pass
    else:
        while os.getppid() == pid:
            threading.Event().wait(_POLL_S)
    # os._exit from this thread ends the whole forkserver; its children then get SIGKILL (step 2).
    os._exit(0)


_forkserver_pid: int | None = None
_server_pidfd: int | None = None


def _after_fork_in_child() -> None:
    global _forkserver_pid, _server_pidfd
    parent, _forkserver_pid = _forkserver_pid, None
    if parent is None:  # forked by a process the forkserver forked: not ours to tie
        return
    if _server_pidfd is not None:
        os.close(_server_pidfd)
        _server_pidfd = None
    set_parent_death_signal(signal.SIGKILL)
    if os.getppid() != parent:  # the forkserver died between the fork and the prctl
        os._exit(1)


def _install() -> None:
    global _forkserver_pid, _server_pidfd
    server = os.getppid()
    # If the server died before this line, getppid() names a reaper; harmless: the forkserver has no
    # children yet, so its alive pipe is at EOF and it exits by itself after the preloads.
    try:
        _server_pidfd = os.pidfd_open(server)
    except (AttributeError, OSError):
        _server_pidfd = None
    _forkserver_pid = os.getpid()
    os.register_at_fork(after_in_child=_after_fork_in_child)
    threading.Thread(target=_wait_for_exit, args=(server, _server_pidfd), name="semmap-server-watch",
                     daemon=True).start()  # fmt: skip


if _in_forkserver():
    _install()
