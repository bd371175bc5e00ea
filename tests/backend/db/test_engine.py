"""Persistence: migrations, SQLite settings, and a crash in the middle of a write — on
SQLite and, in the PostgreSQL pass, on a real PostgreSQL server (``tests/pg.py``)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest
from sqlalchemy import inspect, text

from backend.db import repository
from backend.db.engine import make_engine, migrate, session_factory
from tests.backend.conftest import database_url


def _url(folder) -> str:
    """The database of this folder: SQLite in it, or its own PostgreSQL database."""
    return database_url(folder) or f"sqlite:///{folder / 'db.sqlite'}"


def _postgres(url: str) -> bool:
    return url.startswith("postgresql")


def _doc(n: int = 5) -> dict:
    return {"format": "seamteach-path/1", "points": [{"p": [0, y, 0], "n": [0, 0, 1]}
                                                     for y in range(n)]}


def test_migrations_create_the_schema(tmp_path):
    url = _url(tmp_path)
    engine = make_engine(url)
    migrate(engine)
    migrate(engine)  # idempotent
    names = set(inspect(engine).get_table_names())
    assert {"taught_paths", "exports", "cell_setups", "joint_specs", "calibrations",
            "alembic_version"} <= names
    with engine.connect() as c:
        assert c.execute(text("SELECT version_num FROM alembic_version")).scalar() == "0005"
        if _postgres(url):
            assert c.execute(text("SELECT version()")).scalar().startswith("PostgreSQL")
        else:
            assert c.execute(text("PRAGMA journal_mode")).scalar() == "wal"
            assert c.execute(text("PRAGMA foreign_keys")).scalar() == 1


def _database_at(tmp_path, revision: str):
    """A database migrated to ``revision`` only (an older installation's)."""
    from alembic import command
    from alembic.config import Config

    from backend.db.engine import MIGRATIONS

    engine = make_engine(_url(tmp_path))
    cfg = Config()
    cfg.set_main_option("script_location", str(MIGRATIONS))
    with engine.begin() as conn:
        cfg.attributes["connection"] = conn
        command.upgrade(cfg, revision)
    return engine


def test_a_version_1_database_upgrades_keeping_its_paths(tmp_path):
    engine = _database_at(tmp_path, "0001")
    with engine.begin() as conn:  # as version 1 wrote it (today's model has more columns)
        conn.execute(text("INSERT INTO taught_paths (name, notes, created, source, document, "
                          "statistics, points, length_mm) VALUES ('old', '', '2026-01-01', "
                          "'', '{}', '{}', 5, 4.0)"))
    migrate(engine)
    with session_factory(engine)() as db:
        assert [r.name for r in repository.page(db, 0, 10)[0]] == ["old"]
        assert repository.latest_cell(db) is None
        repository.save_cell(db, {"tool": {}})
        assert repository.latest_cell(db).id == 1


def test_upgrading_to_unique_names_keeps_every_duplicate(tmp_path):
    from sqlalchemy.exc import IntegrityError

    engine = _database_at(tmp_path, "0002")
    with engine.begin() as conn:  # three paths of one name, as version 2 allowed
        for _ in range(3):
            conn.execute(text("INSERT INTO taught_paths (name, notes, created, source, "
                              "document, statistics, points, length_mm) VALUES ('seam', '', "
                              "'2026-01-01', '', '{}', '{}', 5, 4.0)"))
    migrate(engine)
    with session_factory(engine)() as db:
        names = sorted(r.name for r in repository.page(db, 0, 10)[0])
        assert names == ["seam", "seam (#2)", "seam (#3)"]
        with pytest.raises(IntegrityError):  # the database itself refuses a duplicate
            repository.save(db, "seam", "", _doc())
        assert repository.page(db, 0, 10)[1] == 3


def test_upgrading_to_seams_names_each_old_path_its_own_seam(tmp_path):
    engine = _database_at(tmp_path, "0003")
    with engine.begin() as conn:
        conn.execute(text("INSERT INTO taught_paths (name, notes, created, source, document, "
                          "statistics, points, length_mm) VALUES ('door 2', '', '2026-01-01', "
                          "'', '{}', '{}', 5, 4.0)"))
    migrate(engine)
    with session_factory(engine)() as db:
        (row,) = repository.page(db, 0, 10)[0]
        assert row.seam == "door 2" and row.spec_id is None
        assert repository.save(db, "door 3", "", _doc(), seam="door 2").seam == "door 2"
        rows, left_out = repository.parts_of_seam(db, "door 2", 10)
        assert [r.name for r in rows] == ["door 2", "door 3"] and left_out == 0
        repository.save(db, "door 4", "", _doc(), seam="door 2")
        # at most 12 points together: the two newest parts (5 + 5), the oldest left out
        rows, left_out = repository.parts_of_seam(db, "door 2", 10, max_points=12)
        assert [r.name for r in rows] == ["door 3", "door 4"] and left_out == 1
        rows, left_out = repository.parts_of_seam(db, "door 2", 1)
        assert [r.name for r in rows] == ["door 4"] and left_out == 2
        a = repository.save_spec(db, "s", {"x": 1})
        b = repository.save_spec(db, "s", {"x": 2})
        assert (a.version, b.version) == (1, 2)
        assert [r.id for r in repository.latest_specs(db)] == [b.id]


def test_deleting_a_path_deletes_its_export_history(tmp_path):
    engine = make_engine(_url(tmp_path))
    migrate(engine)
    with session_factory(engine)() as db:
        row = repository.save(db, "a", "", _doc())
        repository.record_export(db, row, "csv", "a.csv", {})
        repository.delete(db, row)
    with engine.connect() as c:
        assert c.execute(text("SELECT count(*) FROM exports")).scalar() == 0


def test_a_crash_in_the_middle_of_a_write_leaves_no_trace(tmp_path):
    url = _url(tmp_path)
    engine = make_engine(url)
    migrate(engine)
    with session_factory(engine)() as db:
        repository.save(db, "kept", "", _doc())
    engine.dispose()
    # a writer that dies (SIGKILL) after flushing a large row, before the commit
    script = textwrap.dedent(f"""
        import os, signal
        from backend.db.engine import TaughtPathRow, make_engine, session_factory
        engine = make_engine({url!r})
        db = session_factory(engine)()
        db.begin()
        doc = {{"format": "seamteach-path/1", "points": [{{"p": [0, y, 0], "n": [0, 0, 1]}}
                                                       for y in range(200000)]}}
        db.add(TaughtPathRow(name="lost", document=doc, statistics={{}}))
        db.flush()
        os.kill(os.getpid(), signal.SIGKILL)
    """)
    r = subprocess.run([sys.executable, "-c", script], capture_output=True, timeout=120)
    assert r.returncode == -9, r.stderr.decode()
    engine = make_engine(url)
    with engine.connect() as c:
        if not _postgres(url):
            assert c.execute(text("PRAGMA integrity_check")).scalar() == "ok"
        names = [n for (n,) in c.execute(text("SELECT name FROM taught_paths"))]
    assert names == ["kept"]


def _serve(tmp_path):
    env = {**__import__("os").environ, "SEAMTEACH_PREVIEW": "false",
           "SEAMTEACH_VISER_ENABLED": "false"}
    return subprocess.run([sys.executable, "-m", "backend.cli", "serve", "--port", "0",
                           "--data", str(tmp_path)], capture_output=True, text=True,
                          timeout=120, env=env)


@pytest.mark.sqlite_only
def test_a_corrupt_or_empty_database_is_one_line_naming_the_file(tmp_path):
    from backend.db.engine import DatabaseFileError, open_database

    db = tmp_path / "seamteach.db"
    engine = open_database(f"sqlite:///{db}")  # a good start leaves a backup
    with session_factory(engine)() as s:
        repository.save(s, "kept", "", _doc())
    engine.dispose()
    open_database(f"sqlite:///{db}").dispose()  # the next good start backs it up
    assert (tmp_path / "seamteach.db.bak").is_file()
    db.write_bytes(db.read_bytes()[:1000])  # truncated
    for f in (tmp_path / "seamteach.db-wal", tmp_path / "seamteach.db-shm"):
        f.unlink(missing_ok=True)
    r = _serve(tmp_path)
    assert r.returncode == 1
    message = (r.stdout + r.stderr).strip()
    assert "Traceback" not in message and len(message.splitlines()) <= 3, message
    assert "seamteach.db" in message and "seamteach.db.bak" in message
    db.write_bytes(b"")  # zero length: refused, not taken as empty
    with pytest.raises(DatabaseFileError, match="empty"):
        open_database(f"sqlite:///{db}")
    # the backup restores the paths
    db.write_bytes((tmp_path / "seamteach.db.bak").read_bytes())
    engine = open_database(f"sqlite:///{db}")
    with session_factory(engine)() as s:
        assert [r.name for r in repository.page(s, 0, 10)[0]] == ["kept"]


def test_a_heavy_work_process_keeps_a_few_engines_and_reads_each_database(tmp_path):
    """``in_session`` (how a heavy-work process reads): each URL's own rows, and only the
    newest engines kept open (a long-lived worker serves many databases in the tests)."""
    from sqlalchemy import text

    from backend.db import engine as eng

    urls = []
    for k in range(eng.KEPT_ENGINES + 2):
        url = f"sqlite:///{tmp_path / f'db{k}.sqlite'}"
        e = eng.make_engine(url)
        with e.begin() as c:
            c.execute(text("CREATE TABLE t (v INTEGER)"))
            c.execute(text("INSERT INTO t VALUES (:v)"), {"v": k})
        e.dispose()
        urls.append(url)
    for k, url in enumerate(urls):
        got = eng.in_session(url, lambda db: db.execute(text("SELECT v FROM t")).scalar())
        assert got == k
    assert list(eng._factories)[-eng.KEPT_ENGINES:] == urls[-eng.KEPT_ENGINES:]
    assert len([u for u in eng._factories if u in urls]) == eng.KEPT_ENGINES
