"""The console's login limits: wrong tokens counted per browser address (kept across
reconnects, so closing the websocket resets nothing) and over all addresses, with a
lockout that doubles each time; every failed login is logged with its address.

Time comes from ``clock`` (``time.monotonic`` by default; tests drive their own)."""

from __future__ import annotations

import logging
import secrets
import threading
import time
from collections import OrderedDict, deque
from collections.abc import Callable
from dataclasses import dataclass

log = logging.getLogger("seamteach.console")


@dataclass(frozen=True)
class LoginResult:
    """``ok``: the token was right; else ``reason`` says why it was refused and
    ``retry_after_s`` when the next try may be made (0: at once)."""

    ok: bool
    reason: str = ""
    retry_after_s: float = 0.0
    tries_left: int = 0

    def __bool__(self) -> bool:
        return self.ok


@dataclass
class _Address:
    failures: int = 0  # wrong tries since the last lockout (or success)
    lockouts: int = 0  # lockouts so far: each one doubles the next
    locked_until: float = -1.0


class LoginGuard:
    """Checks tokens within limits: ``max_attempts`` wrong tries per address, then that
    address is locked out for ``lockout_s`` (doubling with each further lockout, at most
    ``max_lockout_s``); over all addresses at most ``max_overall`` wrong tries per
    ``window_s``, after which every login waits until the window has room. At most
    ``max_addresses`` addresses are remembered (the longest quiet go first)."""

    def __init__(self, token: str, *, max_attempts: int = 5, lockout_s: float = 30.0,
                 max_lockout_s: float = 3600.0, max_overall: int = 20,
                 window_s: float = 60.0, max_addresses: int = 10_000,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self._token = token.encode("utf-8")
        self.max_attempts, self.lockout_s, self.max_lockout_s = (max_attempts, lockout_s,
                                                                 max_lockout_s)
        self.max_overall, self.window_s, self.max_addresses = (max_overall, window_s,
                                                               max_addresses)
        self.clock = clock
        self._lock = threading.Lock()
        self._by_address: OrderedDict[str, _Address] = OrderedDict()
        self._recent: deque[float] = deque()  # times of wrong tries, all addresses
        #: failed logins so far (all addresses)
        self.failures = 0

    def check(self, address: str, given: str) -> LoginResult:
        """One login try from ``address`` (see the class)."""
        with self._lock:
            now = self.clock()
            entry = self._by_address.pop(address, None) or _Address()
            self._by_address[address] = entry  # most recent last
            while len(self._by_address) > self.max_addresses:
                self._by_address.popitem(last=False)
            while self._recent and self._recent[0] <= now - self.window_s:
                self._recent.popleft()
            if entry.locked_until > now:
                return LoginResult(False, "locked out after too many wrong tokens",
                                   entry.locked_until - now)
            if len(self._recent) >= self.max_overall:
                wait = self._recent[0] + self.window_s - now
                return LoginResult(False, "too many wrong tokens from all browsers: wait",
                                   wait)
            if secrets.compare_digest(given.encode("utf-8"), self._token):
                entry.failures, entry.lockouts = 0, 0
                return LoginResult(True)
            self.failures += 1
            entry.failures += 1
            self._recent.append(now)
            log.warning("console: failed login from %s (%d wrong in a row)", address,
                        entry.failures)
            if entry.failures >= self.max_attempts:
                wait = min(self.lockout_s * 2.0 ** entry.lockouts, self.max_lockout_s)
                entry.lockouts += 1
                entry.failures = 0
                entry.locked_until = now + wait
                log.warning("console: %s locked out for %.0f s", address, wait)
                return LoginResult(False, "wrong token; locked out", wait)
            return LoginResult(False, "wrong token", 0.0,
                               self.max_attempts - entry.failures)
