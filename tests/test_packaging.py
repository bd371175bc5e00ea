"""The project's packaging: console script, container files (no Docker engine here)."""

import tomllib
from importlib.metadata import version
from pathlib import Path

import yaml
from typer.testing import CliRunner

from backend.cli import app

ROOT = Path(__file__).resolve().parents[1]


def test_version_option() -> None:
    result = CliRunner().invoke(app, ["--version"])
    assert result.exit_code == 0 and result.output.strip() == f"seamteach {version('seamteach')}"


def test_pyproject_declares_the_console_script_and_packages() -> None:
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert meta["project"]["scripts"]["seamteach"] == "backend.cli:main"
    assert meta["project"]["requires-python"] == ">=3.11"
    deps = " ".join(meta["project"]["dependencies"])
    for name in ("numpy", "opencv-python-headless", "scipy", "pydantic", "fastapi", "uvicorn",
                 "viser", "sqlalchemy", "typer", "rich"):
        assert name in deps, name


def test_compose_declares_service_ports_and_data_volume() -> None:
    compose = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    service = compose["services"]["seamteach"]
    assert service["build"] == "."
    assert {"8000:8000", "8080:8080"} <= set(service["ports"])
    mounts = [v.split(":") for v in service["volumes"]]
    assert ["seamteach-data", "/data"] in mounts
    assert "seamteach-data" in compose["volumes"]
    assert service["environment"]["SEAMTEACH_DATA_DIR"] == "/data"


def test_dockerfile_base_ports_and_command() -> None:
    lines = (ROOT / "Dockerfile").read_text().splitlines()
    assert lines[0] == "FROM python:3.11-slim"
    assert "EXPOSE 8000 8080" in lines
    assert any(line.startswith("CMD") and "serve" in line for line in lines)
    assert 'VOLUME ["/data"]' in lines
