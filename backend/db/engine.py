"""Persistence: SQLAlchemy 2 models of taught paths and their export history, the engine
(SQLite in WAL mode with foreign keys on by default; any SQLAlchemy URL works) and the
schema migrations (Alembic, run to head at start-up)."""

from __future__ import annotations

import errno
import json
import logging
import os
import shutil
import sqlite3
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, TypeVar

from sqlalchemy import (
    JSON,
    DateTime,
    Engine,
    Float,
    ForeignKey,
    Integer,
    String,
    Text,
    UniqueConstraint,
    create_engine,
    event,
)
from sqlalchemy.exc import DatabaseError
from sqlalchemy.orm import DeclarativeBase, Mapped, mapped_column, relationship, sessionmaker

from backend.runtime.heavy import loads
from core.formats.atomic import fsync_directory

log = logging.getLogger("seamteach.db")
T = TypeVar("T")

MIGRATIONS = Path(__file__).with_name("migrations")


class JsonText(str):
    """A JSON document already serialized (a taught path streamed from its session's
    log): a JSON column stores this text as it is instead of serializing it again."""


def _dumps(value: Any) -> str:
    """The engine's JSON serializer: :class:`JsonText` as it is, anything else by json."""
    return str.__str__(value) if isinstance(value, JsonText) else json.dumps(value)


class Base(DeclarativeBase):
    pass


def _now() -> datetime:
    return datetime.now(UTC)


class TaughtPathRow(Base):
    __tablename__ = "taught_paths"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200), index=True, unique=True)
    notes: Mapped[str] = mapped_column(Text, default="")
    created: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=_now)
    source: Mapped[str] = mapped_column(String(300), default="")
    calibration: Mapped[dict[str, Any] | None] = mapped_column(JSON, nullable=True)
    document: Mapped[dict[str, Any]] = mapped_column(JSON)  # the seamteach-path/1 document
    statistics: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    points: Mapped[int] = mapped_column(Integer, default=0)
    length_mm: Mapped[float] = mapped_column(Float, default=0.0)
    #: paths of one seam (parts of a series) share it: charted together (SPC)
    seam: Mapped[str] = mapped_column(String(200), index=True, default="", server_default="")
    #: the joint specification (a version's id) this part is judged by; None: none chosen
    spec_id: Mapped[int | None] = mapped_column(Integer, nullable=True, default=None)
    #: the stored calibration version it was taught with (None: not a stored one)
    calibration_version: Mapped[int | None] = mapped_column(Integer, nullable=True,
                                                            default=None)
    exports: Mapped[list[ExportRow]] = relationship(back_populates="path",
                                                    cascade="all, delete-orphan",
                                                    passive_deletes=True)


class ExportRow(Base):
    __tablename__ = "exports"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    path_id: Mapped[int] = mapped_column(ForeignKey("taught_paths.id", ondelete="CASCADE"),
                                         index=True)
    created: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=_now)
    format: Mapped[str] = mapped_column(String(40))
    filename: Mapped[str] = mapped_column(String(300))
    options: Mapped[dict[str, Any]] = mapped_column(JSON, default=dict)
    path: Mapped[TaughtPathRow] = relationship(back_populates="exports")


class CellSetupRow(Base):
    """One version of the robot cell setup (``backend.schemas.CellSetupModel`` as JSON);
    the newest is in use, older ones stay for the record (exports name their version)."""

    __tablename__ = "cell_setups"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)  # the version
    created: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=_now)
    setup: Mapped[dict[str, Any]] = mapped_column(JSON)


class JointSpecRow(Base):
    """One version of a joint specification (``backend.schemas.JointSpecModel`` as
    JSON): an edit stores the next version under the same name, older ones stay (reports
    name the version they were judged by)."""

    __tablename__ = "joint_specs"
    __table_args__ = (UniqueConstraint("name", "version", name="uq_joint_specs_name_version"),)

    id: Mapped[int] = mapped_column(Integer, primary_key=True)
    name: Mapped[str] = mapped_column(String(200), index=True)
    version: Mapped[int] = mapped_column(Integer)
    created: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=_now)
    spec: Mapped[dict[str, Any]] = mapped_column(JSON)


class CalibrationRow(Base):
    """One calibration version (the ``calibration.json`` document, its residuals and
    uncertainty among its keys); the one in use is the most recently ``activated``."""

    __tablename__ = "calibrations"

    id: Mapped[int] = mapped_column(Integer, primary_key=True)  # the version
    created: Mapped[datetime] = mapped_column(DateTime(timezone=True), default=_now)
    author: Mapped[str] = mapped_column(String(200), default="", server_default="")
    note: Mapped[str] = mapped_column(Text, default="", server_default="")
    fingerprint: Mapped[str] = mapped_column(String(80), index=True)
    document: Mapped[dict[str, Any]] = mapped_column(JSON)
    activated: Mapped[datetime | None] = mapped_column(DateTime(timezone=True), nullable=True)


def make_engine(url: str) -> Engine:
    """An engine for ``url``; SQLite gets WAL journaling, foreign keys and a busy
    timeout on every connection (so concurrent readers never block the writer)."""
    is_sqlite = url.startswith("sqlite")
    kwargs: dict[str, Any] = {"connect_args": {"check_same_thread": False, "timeout": 30}} \
        if is_sqlite else {"pool_pre_ping": True}
    # documents are large: the fast parser, without collector pauses
    engine = create_engine(url, json_deserializer=loads, json_serializer=_dumps, **kwargs)
    if is_sqlite:
        @event.listens_for(engine, "connect")
        def _pragmas(dbapi_conn: Any, _record: Any) -> None:
            cur = dbapi_conn.cursor()
            cur.execute("PRAGMA journal_mode=WAL")
            cur.execute("PRAGMA foreign_keys=ON")
            cur.execute("PRAGMA synchronous=NORMAL")
            cur.close()
    return engine


def migrate(engine: Engine) -> None:
    """Bring the database schema to the newest revision (Alembic)."""
    from alembic import command
    from alembic.config import Config

    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    with engine.begin() as conn:
        cfg.attributes["connection"] = conn
        command.upgrade(cfg, "head")


def session_factory(engine: Engine) -> sessionmaker:
    return sessionmaker(engine, expire_on_commit=False)


_factories: dict[str, sessionmaker] = {}
#: the engines a heavy-work process keeps (the newest used; the others disposed)
KEPT_ENGINES = 4


def in_session(database_url: str, work: Callable[..., T], *args: Any) -> T:
    """``work(db, *args)`` with a session on ``database_url`` (the database the server has
    opened and migrated): how a heavy-work process (backend.runtime.offload) reads and records.
    One engine per URL and process, kept for the next job (the :data:`KEPT_ENGINES`
    newest)."""
    factory = _factories.pop(database_url, None)
    if factory is None:
        factory = session_factory(make_engine(database_url))
    _factories[database_url] = factory  # (the newest last)
    while len(_factories) > KEPT_ENGINES:
        oldest = next(iter(_factories))
        _factories.pop(oldest).kw["bind"].dispose()
    with factory() as db:
        return work(db, *args)


class DatabaseFileError(RuntimeError):
    """The database file cannot be used (the message names it and says what to do)."""


def _sqlite_file(url: str) -> Path | None:
    if not url.startswith("sqlite:///") or url.endswith(":memory:"):
        return None
    return Path(url[len("sqlite:///"):])


def _backup(path: Path, backup: Path) -> None:
    """SQLite's online backup of ``path`` into a temporary file beside ``backup``, fsynced
    and renamed over it: the last good copy is never half-written."""
    tmp = backup.with_name(f".{backup.name}.{os.getpid()}.part")
    try:
        src, dst = sqlite3.connect(path), sqlite3.connect(tmp)
        try:
            src.backup(dst)
            dst.execute("PRAGMA journal_mode=DELETE")  # one self-contained file
        finally:
            dst.close()
            src.close()
        with open(tmp, "rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, backup)
        fsync_directory(backup.parent)
    finally:
        tmp.unlink(missing_ok=True)


def _disk_full(path: Path) -> bool:
    """Is the file system holding ``path`` out of space (less than a SQLite page left)?"""
    try:
        return shutil.disk_usage(path.parent).free < 65536
    except OSError:
        return False


def open_database(url: str) -> Engine:
    """The engine for ``url`` with the schema migrated; a SQLite file is checked first (a
    zero-length file is refused, not taken as an empty database) and, once it opened,
    backed up beside it (``<name>.bak``, SQLite's online backup) so that a corrupt file
    can be restored. :class:`DatabaseFileError` with a one-line reason otherwise."""
    path = _sqlite_file(url)
    backup = path.with_name(path.name + ".bak") if path is not None else None
    name = path.name if path is not None else "it"
    restore = (f"; restore the last good copy with: cp {backup} {path} (or move {name} "
               "away to start with an empty database)") if backup is not None and \
        backup.is_file() else f"; move {name} away to start empty"
    if path is not None and path.is_file() and path.stat().st_size == 0:
        raise DatabaseFileError(f"{path}: the database file is empty (0 bytes), not a "
                                f"database{restore}")
    engine = make_engine(url)
    try:
        migrate(engine)
        if path is not None and backup is not None:
            try:
                _backup(path, backup)
            except OSError as exc:  # a full disk: the database is intact, start without
                if exc.errno not in (errno.ENOSPC, errno.EDQUOT):
                    raise
                log.warning("%s: no backup made, the disk is full (%s); the server starts, "
                            "saving answers 507 until there is room", path, exc.strerror)
    except DatabaseError as exc:
        engine.dispose()
        if path is not None and _disk_full(path):
            raise DatabaseFileError(f"{path}: the disk holding it is full: free some space "
                                    "and start again (the database was not changed)"
                                    ) from None
        reason = str(exc.orig).splitlines()[0] if exc.orig is not None else str(exc)
        raise DatabaseFileError(f"{path or url}: not a usable database ({reason}){restore}"
                                ) from None
    return engine
