"""Recordings in the data folder."""

from __future__ import annotations

from fastapi import APIRouter

from backend.deps import DataDirDep, RecordingsDirDep
from backend.runtime import datafolder
from backend.schemas import RecordingInfo

router = APIRouter(prefix="/api/recordings", tags=["recordings"])


@router.get("", response_model=list[RecordingInfo])
def recordings(data_dir: DataDirDep, recordings_dir: RecordingsDirDep) -> list[RecordingInfo]:
    """Recording folders under ``recordings/`` in the data folder (replay one with
    ``POST /api/teach/start``, source kind "recording")."""
    return [RecordingInfo(path=path, frames=len(rec), fps=rec.fps,
                          image_size=list(rec.image_size))
            for path, rec in datafolder.recordings(data_dir, recordings_dir)]
