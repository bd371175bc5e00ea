"""The one settings object of the service, read from SEAMTEACH_* environment variables."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="SEAMTEACH_", extra="ignore")

    host: str = "127.0.0.1"
    api_port: int = Field(8000, ge=0, le=65535)
    viser_port: int = Field(8080, ge=0, le=65535)
    viser_enabled: bool = True
    data_dir: Path = Path("data")
    workpiece: str = "saddle"  # simulated sensor: the built-in workpiece under the camera
    seed: int = 0
    fps: float = Field(30.0, gt=0, le=1000)
