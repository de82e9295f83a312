"""Access to the console: who may reach it, and who may command the rig.

- A console bound to a loopback address (127.0.0.0/8, ::1, ``localhost``) needs no token,
  but it answers only requests whose ``Host`` names a loopback address (a web page elsewhere
  cannot reach it by a rebound DNS name) and websockets whose ``Origin``, when sent, is the
  console's own (another site's script cannot open one).
- Bound to any other address it requires a token (printed at start): in the query
  (``?token=``, the printed address carries it), the ``X-Console-Token`` header, or the
  cookie the page gets from its first load. The comparison is constant-time.
- :class:`Lease`: one controlling client at a time. The first client to connect while no
  one controls gets control; the others watch read-only until the controller releases it or
  goes away, then "Take control" gives it to whoever asks first. The emergency stop is not
  leased: every client may press it.
"""

from __future__ import annotations

import hmac
import ipaddress
import secrets
import threading
from urllib.parse import urlsplit

__all__ = ["is_loopback", "new_token", "token_ok", "host_allowed", "origin_allowed", "Lease",
           "COOKIE"]

COOKIE = "cs_console_token"
_LOOPBACK_NAMES = {"localhost", "localhost.localdomain", "ip6-localhost"}


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an address or name, IPv6 with or without brackets) is loopback."""
    h = host.strip().strip("[]").lower()
    if h in _LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(h).is_loopback
    except ValueError:
        return False


def new_token() -> str:
    return secrets.token_urlsafe(18)


def token_ok(given: str | None, token: str | None) -> bool:
    """No token required, or ``given`` is it."""
    if token is None:
        return True
    if not isinstance(given, str) or not given:
        return False
    return hmac.compare_digest(given.encode(), token.encode())


def _host_part(value: str) -> str:
    v = value.strip()
    if v.startswith("["):
        return v[1:v.find("]")] if "]" in v else v
    return v.rsplit(":", 1)[0] if v.count(":") == 1 else v


def host_allowed(host_header: str | None, loopback_only: bool) -> bool:
    """A loopback console answers only a ``Host`` that is loopback."""
    if not loopback_only:
        return True
    return bool(host_header) and is_loopback(_host_part(host_header))


def origin_allowed(origin: str | None, host_header: str | None) -> bool:
    """A websocket's ``Origin`` (browsers always send one) must be the console itself."""
    if origin is None:
        return True  # not a browser (a script with the token, a test client)
    try:
        parts = urlsplit(origin)
    except ValueError:
        return False
    return bool(host_header) and parts.netloc.lower() == host_header.strip().lower()


class Lease:
    """The controlling client (by id); thread-safe."""

    def __init__(self):
        self._lock = threading.Lock()
        self.holder: int | None = None

    def join(self, client: int) -> bool:
        """A new client: it controls if no one does. Returns whether it controls."""
        with self._lock:
            if self.holder is None:
                self.holder = client
            return self.holder == client

    def take(self, client: int) -> tuple[bool, str]:
        with self._lock:
            if self.holder in (None, client):
                self.holder = client
                return True, "you control the rig"
            return False, (f"client {self.holder} controls the rig: it must release control "
                           "(or close its page) first")

    def release(self, client: int) -> bool:
        with self._lock:
            if self.holder == client:
                self.holder = None
                return True
            return False

    def controls(self, client: int) -> bool:
        with self._lock:
            return self.holder == client
