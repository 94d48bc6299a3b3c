"""Token auth: the bearer token, login sessions (the page's cookie), and short-lived signed tickets.

The token is ``$SEMMAP_TOKEN``, or generated at first start, stored in the data folder (mode
0600) and printed once. Logging in with it gives a random session id as the cookie, never the
token itself; the server keeps the id's hash (SQLite, so a login survives a restart) and logout
deletes it. Tickets (``?ticket=``) are for URLs a browser cannot add a header to (server-sent
events, the viewer); each is itsdangerous's timestamped signature of its scope under a key derived from
the token (the scope itself stays out of the ticket: the URL names it), so they survive a restart and die
with a token change, as logins do.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import re
import secrets
import sqlite3
import sys
import threading
import time
from pathlib import Path

from itsdangerous import BadSignature, SignatureExpired, TimestampSigner

COOKIE_NAME = "semmap_session"
TOKEN_FILE = "token"
#: A ticket as :meth:`TicketSigner.issue` writes it: the signing time (url-safe base64, at most 12 chars), a dot,
#: the HMAC-SHA256 signature (43 url-safe base64 chars).
_TICKET = re.compile(r"[A-Za-z0-9_-]{1,12}\.[A-Za-z0-9_-]{43}")


def load_or_create_token(data_dir: Path, configured: str | None) -> str:
    """The configured token, else the stored one, else a new one (stored, printed once to stderr)."""
    if configured:
        return configured
    path = data_dir / TOKEN_FILE
    if path.is_file():
        return path.read_text().strip()
    data_dir.mkdir(mode=0o700, parents=True, exist_ok=True)
    token = secrets.token_urlsafe(32)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as fh:
        fh.write(token + "\n")
    print(f"semmap: generated API token (stored in {path}): {token}", file=sys.stderr, flush=True)
    return token


def tokens_equal(given: str | None, token: str) -> bool:
    return given is not None and hmac.compare_digest(given.encode(), token.encode())


class TicketSigner:
    """Signs ``scope`` strings (``"job:<id>"``, ``"viewer:<session>"``) with an expiry."""

    def __init__(self, token: str, *, lifetime: float) -> None:
        self._signer = TimestampSigner(token, salt="semmap-ticket", digest_method=hashlib.sha256)
        self.lifetime = lifetime

    def issue(self, scope: str) -> tuple[str, int]:
        """A ticket for ``scope`` and its expiry (Unix seconds)."""
        signed = self._signer.sign(scope).decode()  # "<scope>.<time>.<signature>"
        ticket = signed[len(scope) + 1:]
        stamp = self._signer.unsign(signed, return_timestamp=True)[1]  # the signing time it wrote
        return ticket, int(stamp.timestamp() + self.lifetime)

    def check(self, ticket: str, scope: str) -> str | None:
        """None when valid, else why not (for the 401 message)."""
        # Strictly the issued shape first, so nothing odd (5,000 characters, non-ASCII text) reaches the decoder.
        if _TICKET.fullmatch(ticket) is None:
            return "ticket: malformed"
        try:
            self._signer.unsign(f"{scope}.{ticket}", max_age=self.lifetime)
        except SignatureExpired:
            return "ticket: expired"
        except BadSignature:
            return "ticket: not valid for this URL"
        return None


def _fingerprint(token: str) -> str:
    return hashlib.sha256(b"semmap-login\0" + token.encode()).hexdigest()


class LoginSessions:
    """Login cookies: a random id per login, kept as its SHA-256 with an expiry in the ``logins`` table.

    A login is valid until it expires, its cookie is logged out, or the token changes (each row names the
    token it was granted under). Reads are served from memory; writes go to SQLite at once."""

    def __init__(self, db_path: Path, *, token: str, lifetime: float) -> None:
        self.lifetime = lifetime
        self._token = _fingerprint(token)
        self._lock = threading.Lock()
        self._db = sqlite3.connect(db_path, check_same_thread=False, isolation_level=None, timeout=30)
        self._db.execute("CREATE TABLE IF NOT EXISTS logins (id TEXT PRIMARY KEY, token TEXT NOT NULL, expires REAL NOT NULL)")
        self._db.execute("DELETE FROM logins WHERE token != ? OR expires < ?", (self._token, time.time()))
        rows = self._db.execute("SELECT id, expires FROM logins").fetchall()
        self._live: dict[str, float] = {str(i): float(e) for i, e in rows}

    @staticmethod
    def _key(session_id: str) -> str:
        return hashlib.sha256(session_id.encode("utf-8", "surrogatepass")).hexdigest()

    def create(self, *, now: float | None = None) -> str:
        """A new session id (the cookie's value)."""
        session_id = secrets.token_urlsafe(32)
        expires = (now if now is not None else time.time()) + self.lifetime
        with self._lock:
            # Expired logins go at the next login: the table holds no more than the live ones and a day's worth.
            self._db.execute("DELETE FROM logins WHERE expires < ?", (expires - self.lifetime,))
            self._live = {k: e for k, e in self._live.items() if e >= expires - self.lifetime}
            self._db.execute("INSERT INTO logins VALUES (?, ?, ?)", (self._key(session_id), self._token, expires))
            self._live[self._key(session_id)] = expires
        return session_id

    def valid(self, session_id: str | None, *, now: float | None = None) -> bool:
        if not session_id:
            return False
        expires = self._live.get(self._key(session_id))
        return expires is not None and expires >= (now if now is not None else time.time())

    def revoke(self, session_id: str | None) -> None:
        """Logout: the cookie no longer works, here or after a restart."""
        if not session_id:
            return
        key = self._key(session_id)
        with self._lock:
            self._live.pop(key, None)
            self._db.execute("DELETE FROM logins WHERE id = ?", (key,))

    def close(self) -> None:
        with self._lock:
            self._db.close()
