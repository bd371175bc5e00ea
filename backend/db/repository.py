"""Taught paths in the database: save, list, get, delete, record an export."""

from __future__ import annotations

from datetime import UTC, datetime
from typing import Any

import numpy as np
from sqlalchemy import delete as sql_delete
from sqlalchemy import func, select
from sqlalchemy.orm import Session, defer

from backend.db.engine import (
    CalibrationRow,
    CellSetupRow,
    ExportRow,
    JointSpecRow,
    JsonText,
    TaughtPathRow,
)
from core.formats.pathfile import path_from_document


def save(db: Session, name: str, notes: str, document: dict[str, Any],
         replace: TaughtPathRow | None = None, seam: str | None = None,
         text: JsonText | None = None) -> TaughtPathRow:
    """Validate ``document`` (FormatError names the field) and store it in one
    transaction: a crash mid-write leaves no partial row. With ``replace``, that row takes
    the new document (same id, its export history kept) instead of a new row. ``seam``:
    the seam it is a part of (default: the name; a replaced row keeps its own). A name
    already used raises IntegrityError (the column is unique). ``text``: the document
    as JSON text, stored instead of ``document`` (which is then read for the row's fields
    only and may lack its detections: a long session's, streamed into the text)."""
    path = path_from_document(document, "document")
    stats = document.get("statistics") if isinstance(document.get("statistics"), dict) else {}

    length = float(np.linalg.norm(np.diff(path.p, axis=0), axis=1).sum()) if len(path.p) > 1 \
        else 0.0
    fields = {"name": name, "notes": notes, "source": str(document.get("source", ""))[:300],
              "calibration": document.get("calibration")
              if isinstance(document.get("calibration"), dict) else None,
              "document": document if text is None else text, "statistics": stats,
              "points": len(path.p), "length_mm": length}
    if seam is not None or replace is None:
        fields["seam"] = seam if seam is not None else name
    try:
        if replace is None:
            row = TaughtPathRow(**fields)
            db.add(row)
        else:
            row = replace
            for key, value in fields.items():
                setattr(row, key, value)
            row.created = datetime.now(UTC)
        db.commit()
    except Exception:
        db.rollback()
        raise
    if text is not None:  # read back as a document when asked, never as the text
        db.expire(row, ["document"])
    return row


def by_name(db: Session, name: str) -> TaughtPathRow | None:
    return db.scalars(select(TaughtPathRow).options(defer(TaughtPathRow.document))
                      .where(TaughtPathRow.name == name)).first()


def page(db: Session, offset: int, limit: int) -> tuple[list[TaughtPathRow], int]:
    total = db.scalar(select(func.count()).select_from(TaughtPathRow)) or 0
    rows = db.scalars(select(TaughtPathRow).options(defer(TaughtPathRow.document),
                                                    defer(TaughtPathRow.calibration))
                      .order_by(TaughtPathRow.id.desc()).offset(offset).limit(limit)).all()
    return list(rows), int(total)


def get(db: Session, path_id: int) -> TaughtPathRow | None:
    return db.get(TaughtPathRow, path_id)


def delete(db: Session, row: TaughtPathRow) -> None:
    db.delete(row)
    db.commit()


def record_export(db: Session, row: TaughtPathRow, fmt: str, filename: str,
                  options: dict[str, Any]) -> None:
    db.add(ExportRow(path_id=row.id, format=fmt, filename=filename, options=options))
    db.flush()
    old = db.scalars(select(ExportRow.id).where(ExportRow.path_id == row.id)
                     .order_by(ExportRow.id.desc()).offset(MAX_EXPORT_HISTORY)).all()
    if old:
        db.execute(sql_delete(ExportRow).where(ExportRow.id.in_(old)))
    db.commit()


#: the export history keeps this many exports per path (the newest)
MAX_EXPORT_HISTORY = 100


def latest_cell(db: Session) -> CellSetupRow | None:
    return db.scalars(select(CellSetupRow).order_by(CellSetupRow.id.desc()).limit(1)).first()


def cell_history(db: Session, limit: int) -> list[CellSetupRow]:
    return list(db.scalars(select(CellSetupRow).order_by(CellSetupRow.id.desc())
                           .limit(limit)).all())


def save_cell(db: Session, setup: dict[str, Any]) -> CellSetupRow:
    """A new version of the cell setup (one transaction)."""
    row = CellSetupRow(setup=setup)
    db.add(row)
    db.commit()
    return row


def save_spec(db: Session, name: str, spec: dict[str, Any]) -> JointSpecRow:
    """The next version of the specification ``name`` (1 for a new name), one
    transaction; a concurrent save of the same version raises IntegrityError."""
    last = db.scalar(select(func.max(JointSpecRow.version)).where(JointSpecRow.name == name))
    row = JointSpecRow(name=name, version=int(last or 0) + 1, spec=spec)
    db.add(row)
    try:
        db.commit()
    except Exception:
        db.rollback()
        raise
    return row


def get_spec(db: Session, spec_id: int) -> JointSpecRow | None:
    return db.get(JointSpecRow, spec_id)


def latest_specs(db: Session) -> list[JointSpecRow]:
    """The newest version of every specification, by name."""
    newest = select(JointSpecRow.name, func.max(JointSpecRow.version).label("v")) \
        .group_by(JointSpecRow.name).subquery()
    return list(db.scalars(select(JointSpecRow).join(
        newest, (JointSpecRow.name == newest.c.name) & (JointSpecRow.version == newest.c.v))
        .order_by(JointSpecRow.name)).all())


def spec_versions(db: Session, name: str) -> list[JointSpecRow]:
    return list(db.scalars(select(JointSpecRow).where(JointSpecRow.name == name)
                           .order_by(JointSpecRow.version.desc())).all())


def parts_of_seam(db: Session, seam: str, limit: int, max_points: int | None = None
                  ) -> tuple[list[TaughtPathRow], int]:
    """The newest paths of ``seam`` — at most ``limit``, and as many as hold at most
    ``max_points`` points together (the newest one always) —, oldest first, and how many
    older parts were left out."""
    rows = db.scalars(select(TaughtPathRow).options(defer(TaughtPathRow.document))
                      .where(TaughtPathRow.seam == seam)
                      .order_by(TaughtPathRow.created.desc(), TaughtPathRow.id.desc())).all()
    kept: list[TaughtPathRow] = []
    total = 0
    for row in rows[:limit]:
        if kept and max_points is not None and total + row.points > max_points:
            break
        kept.append(row)
        total += row.points
    return list(reversed(kept)), len(rows) - len(kept)


def save_calibration(db: Session, document: dict[str, Any], fingerprint: str, author: str,
                     note: str, activate: bool) -> CalibrationRow:
    """A new calibration version (activated now when ``activate``), one transaction."""
    row = CalibrationRow(document=document, fingerprint=fingerprint, author=author,
                         note=note, activated=datetime.now(UTC) if activate else None)
    db.add(row)
    db.commit()
    return row


def calibration_by_fingerprint(db: Session, fingerprint: str) -> CalibrationRow | None:
    return db.scalars(select(CalibrationRow).where(CalibrationRow.fingerprint == fingerprint)
                      .order_by(CalibrationRow.id.desc()).limit(1)).first()


def get_calibration(db: Session, version: int) -> CalibrationRow | None:
    return db.get(CalibrationRow, version)


def active_calibration(db: Session) -> CalibrationRow | None:
    """The most recently activated version."""
    return db.scalars(select(CalibrationRow).where(CalibrationRow.activated.is_not(None))
                      .order_by(CalibrationRow.activated.desc(), CalibrationRow.id.desc())
                      .limit(1)).first()


def calibration_history(db: Session, limit: int) -> list[CalibrationRow]:
    return list(db.scalars(select(CalibrationRow).order_by(CalibrationRow.id.desc())
                           .limit(limit)).all())


def mark_active(db: Session, row: CalibrationRow) -> None:
    row.activated = datetime.now(UTC)
    db.commit()
