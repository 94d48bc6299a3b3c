"""A process of its own network namespace, without root: ``unshare(2)`` of a new user and network namespace.

The viewer host (:mod:`server.viewer_child`) calls :func:`isolate` first thing, while it is still
single-threaded (the kernel refuses a new user namespace to a threaded process). Afterwards the
process keeps its user id (the new user namespace maps it to itself), its files and its pipes, but
its network is a loopback of its own: a TCP port it listens on is not in the host's socket tables
and no other process of the machine can connect to it.

Standard library only: :func:`probe` runs this file as a script (``python -I server/netns.py``)
to learn, at the server's start, whether the machine allows it.
"""

from __future__ import annotations

import ctypes
import fcntl
import os
import socket
import struct
import subprocess
import sys

CLONE_NEWUSER = 0x10000000
CLONE_NEWNET = 0x40000000
_SIOCGIFFLAGS, _SIOCSIFFLAGS, _IFF_UP = 0x8913, 0x8914, 0x1
_IFREQ = "16sh14x"  # struct ifreq: the interface's name, then ifr_flags (a short) in the union


def isolate() -> str | None:
    """Move this (single-threaded) process into a new user and network namespace with its loopback up.

    Returns None when done, else why not (the process is then unchanged, or at worst in a user namespace
    of its own with the host's network: callers treat any reason as "not isolated")."""
    if not sys.platform.startswith("linux"):
        return f"unshare: not available on {sys.platform}"
    uid, gid = os.getuid(), os.getgid()
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.unshare(CLONE_NEWUSER | CLONE_NEWNET) != 0:
            return f"unshare(CLONE_NEWUSER | CLONE_NEWNET): {os.strerror(ctypes.get_errno())}"
        # Map our own ids to themselves: files we create keep their owner (setgroups must be denied
        # before an unprivileged process may write its gid_map).
        for name, text in (("uid_map", f"{uid} {uid} 1\n"), ("setgroups", "deny\n"), ("gid_map", f"{gid} {gid} 1\n")):
            with open(f"/proc/self/{name}", "w", encoding="ascii") as f:
                f.write(text)
        # A new network namespace has only a loopback interface, and it is down.
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            flags = struct.unpack(_IFREQ, fcntl.ioctl(s, _SIOCGIFFLAGS, struct.pack(_IFREQ, b"lo", 0)))[1]
            fcntl.ioctl(s, _SIOCSIFFLAGS, struct.pack(_IFREQ, b"lo", flags | _IFF_UP))
    except OSError as exc:
        return f"unshare: {exc}"
    return None


def probe(timeout: float = 60.0) -> str | None:
    """Whether :func:`isolate` works here, tried in a throwaway interpreter: None if it does, else why not."""
    try:
        done = subprocess.run([sys.executable, "-I", os.path.abspath(__file__)], capture_output=True, text=True,
                              timeout=timeout, check=False)  # fmt: skip
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"unshare probe: {exc}"
    if done.returncode == 0:
        return None
    return done.stdout.strip() or done.stderr.strip()[-300:] or f"unshare probe: exit status {done.returncode}"


if __name__ == "__main__":  # the probe: isolate, then check that the loopback of the new namespace works
    problem = isolate()
    if problem is None:
        try:
            with socket.create_server(("127.0.0.1", 0)) as server, socket.create_connection(server.getsockname(), 5):
                pass
        except OSError as exc:
            problem = f"loopback of the new network namespace: {exc}"
    print(problem or "")
    sys.exit(1 if problem else 0)
