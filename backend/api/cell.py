"""The robot cell setup every export uses: tool, work object, home, weld data (stored in
the database, one version per change)."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, HTTPException, Query

from backend import errors
from backend.db import repository
from backend.deps import Auth, DbDep, RobotUrdfDep
from backend.schemas import CellSetupModel, CellSetupVersion, RobotInfo
from backend.services import library

router = APIRouter(prefix="/api/cell", tags=["cell"])


@router.get("", response_model=CellSetupVersion)
def get_cell(db: DbDep) -> CellSetupVersion:
    """The cell setup in use (version 0: the built-in default, nothing stored yet)."""
    return library.cell(db)


@router.put("", response_model=CellSetupVersion, dependencies=[Auth])
def put_cell(setup: CellSetupModel, db: DbDep) -> CellSetupVersion:
    """Replace the cell setup: stored as the next version (the previous ones are kept)."""
    try:
        return library.put_cell(db, setup)
    except errors.Invalid as exc:
        raise HTTPException(422, str(exc)) from None


@router.get("/history", response_model=list[CellSetupVersion])
def cell_history(db: DbDep, limit: Annotated[int, Query(ge=1, le=200)] = 20
                 ) -> list[CellSetupVersion]:
    """The stored versions, newest first."""
    return [CellSetupVersion(version=r.id, created=r.created,
                             setup=CellSetupModel.model_validate(r.setup))
            for r in repository.cell_history(db, limit)]


robots_router = APIRouter(prefix="/api", tags=["cell"])


@robots_router.get("/robots", response_model=list[RobotInfo])
def robots(robot_urdf: RobotUrdfDep) -> list[RobotInfo]:
    """The robot models of the program check (the cell setup's ``robot.model``): each one's
    joint limits and speeds, or why it does not load here."""
    return library.robots(robot_urdf)
