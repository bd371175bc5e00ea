"""A real PostgreSQL server for the backend tests, started from Debian's ``postgresql``
package: ``initdb`` and ``pg_ctl`` in a temporary folder, on a free loopback port, as an
unprivileged user when the tests run as root (PostgreSQL refuses root: ``runuser``). One
server per test process, stopped at exit; each test gets its own database."""

from __future__ import annotations

import atexit
import glob
import hashlib
import os
import pwd
import shutil
import socket
import subprocess
import tempfile
from pathlib import Path

from tests.needs import missing


def _binary(name: str) -> str | None:
    found = sorted(glob.glob(f"/usr/lib/postgresql/*/bin/{name}"))
    return found[-1] if found else shutil.which(name)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class PostgresServer:
    def __init__(self) -> None:
        initdb, pg_ctl = _binary("initdb"), _binary("pg_ctl")
        if initdb is None or pg_ctl is None:
            missing("PostgreSQL is not installed (apt-get install postgresql)")
        try:
            import psycopg  # noqa: F401
        except ImportError:
            missing("psycopg is not installed (pip install -e '.[postgres]')")
        assert initdb is not None and pg_ctl is not None
        self.pg_ctl = pg_ctl
        self.root = Path(tempfile.mkdtemp(prefix="seamteach-pg-"))
        self.data, self.log = self.root / "data", self.root / "server.log"
        self.user: str | None = None
        if os.geteuid() == 0:  # PostgreSQL refuses to run as root
            self.user = "postgres" if _has_user("postgres") else "nobody"
            entry = pwd.getpwnam(self.user)
            os.chown(self.root, entry.pw_uid, entry.pw_gid)
        self.port = _free_port()
        self._run([initdb, "-D", str(self.data), "-U", "postgres", "--auth=trust",
                   "-E", "UTF8", "--no-sync", "--locale=C"])
        self._run([pg_ctl, "-D", str(self.data), "-l", str(self.log), "-w", "-o",
                   f"-p {self.port} -k {self.root} -c listen_addresses=127.0.0.1 "
                   "-c fsync=off -c synchronous_commit=off -c full_page_writes=off "
                   "-c max_connections=200", "start"])
        atexit.register(self.stop)

    def _run(self, cmd: list[str]) -> None:
        if self.user is not None:
            cmd = ["runuser", "-u", self.user, "--", *cmd]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=self.root)
        if r.returncode != 0:
            log = self.log.read_text() if self.log.is_file() else ""
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{r.stdout}\n{r.stderr}\n{log}")

    def url(self, database: str) -> str:
        return f"postgresql+psycopg://postgres@127.0.0.1:{self.port}/{database}"

    def database_for(self, key: str) -> str:
        """The URL of the database of ``key`` (e.g. a test's data folder): created empty the
        first time, the same database (and its data) every later time — a restart test's
        second server sees what the first one stored."""
        import psycopg

        name = "t_" + hashlib.sha256(key.encode()).hexdigest()[:20]
        with psycopg.connect(f"host=127.0.0.1 port={self.port} user=postgres dbname=postgres",
                             autocommit=True) as conn:
            exists = conn.execute("SELECT 1 FROM pg_database WHERE datname = %s",
                                  (name,)).fetchone()
            if not exists:
                conn.execute(f'CREATE DATABASE "{name}"')
        return self.url(name)

    def stop(self) -> None:
        if self.data.is_dir():
            try:
                self._run([self.pg_ctl, "-D", str(self.data), "-m", "immediate", "stop"])
            except Exception:  # already stopped
                pass
        shutil.rmtree(self.root, ignore_errors=True)


def _has_user(name: str) -> bool:
    try:
        pwd.getpwnam(name)
        return True
    except KeyError:
        return False


_server: PostgresServer | None = None


def server() -> PostgresServer:
    """The test process's PostgreSQL server (started on first use)."""
    global _server
    if _server is None:
        _server = PostgresServer()
    return _server


def backend_database() -> str:
    """Which database the backend tests run on: ``sqlite`` (default) or ``postgresql``
    (``SEAMTEACH_TEST_DATABASE``)."""
    return os.environ.get("SEAMTEACH_TEST_DATABASE", "sqlite").lower()
