"""The one settings object of the service, read from SEAMTEACH_* environment variables."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, SecretStr, field_validator, model_validator
from pydantic_settings import BaseSettings, NoDecode, SettingsConfigDict

from core.teach.sources import FRAME_RATE_BOUNDS, FRAME_RATE_FPS

LOOPBACK = ("127.0.0.1", "localhost", "::1")


class Settings(BaseSettings):
    model_config = SettingsConfigDict(env_prefix="SEAMTEACH_", extra="ignore")

    host: str = "127.0.0.1"
    api_port: int = Field(8000, ge=0, le=65535)
    viser_port: int = Field(0, ge=0, le=65535)  # internal (loopback); 0: any free port
    viser_enabled: bool = True
    data_dir: Path = Path("data")
    workpiece: str = "saddle"  # simulated sensor: the built-in workpiece under the camera
    seed: int = 0
    fps: float = Field(FRAME_RATE_FPS, ge=FRAME_RATE_BOUNDS.lo, le=FRAME_RATE_BOUNDS.hi,
                       description="the idle preview's frame rate")
    database_url: str | None = None  # default: SQLite in the data folder
    calibration_path: Path | None = None  # default: calibration.json in the data folder
    # the installation's own robot (cell setup robot.model "urdf"): a URDF file on the
    # server, never a path a client sends
    robot_urdf: Path | None = None
    api_token: str | None = None  # when set, mutating requests need "Bearer <token>"
    max_upload_bytes: int = Field(20_000_000, gt=0)
    preview: bool = True  # render the idle twin for the live view between sessions
    #: keep a simulated sensor process spawned ahead of use (a start answers at once
    #: and runs within about a second)
    warm_sensor: bool = True
    #: a recording folder pylon's camera emulation plays (tests and demos): the emulated
    #: Basler camera then streams its frames, their lights and stage positions from its
    #: frames.jsonl (core/camera/emulation.py); unset, the emulation is not enumerated
    camera_emulation: Path | None = None
    #: the GenTL producer (.cti) of a GenICam camera (the experimental "camera" source)
    gentl_producer: Path | None = None
    #: the cell's PLC serving the stage over OPC UA (opc.tcp://host:port/path; unset: no
    #: OPC UA stage); its node map is the cell setup's (docs/formats.md)
    stage_endpoint: str | None = Field(None, pattern=r"^opc\.tcp://\S+$")
    #: Basic256Sha256 Sign & Encrypt (the default), or none: unencrypted and anonymous
    #: allowed — only on a network where nothing else can reach the PLC
    stage_security: Literal["sign_encrypt", "none"] = "sign_encrypt"
    stage_user: str | None = None
    stage_password: SecretStr | None = None
    #: seamteach's own OPC UA server for the cell's PLC (StartJob, the state, the results:
    #: docs/cell.md); unset: not served
    plc_server_port: int | None = Field(None, ge=1, le=65535)
    plc_server_host: str = "127.0.0.1"
    plc_server_security: Literal["sign_encrypt", "none"] = "sign_encrypt"
    #: who may call its methods: ``name:password,name:password`` (none: no one; reading
    #: stays open to anonymous sessions unless ``plc_anonymous_read`` is false)
    plc_users: Annotated[dict[str, SecretStr], NoDecode] = Field(default_factory=dict)
    plc_anonymous_read: bool = True
    #: the controller format whose program a job says is ready (ProgramReady)
    plc_program_format: str = "json"
    #: browser origins besides the server's own that may use the console and mutate
    allowed_origins: list[str] = Field(default_factory=list)
    #: host names besides the loopback's (and ``host``) that requests may name in their
    #: Host header, e.g. ``cell7.plant.example,10.0.0.7`` (``*``: any; DNS rebinding)
    allowed_hosts: Annotated[list[str], NoDecode] = Field(default_factory=list)

    @field_validator("allowed_hosts", mode="before")
    @classmethod
    def _comma_separated(cls, v: object) -> object:
        if isinstance(v, str):
            return [h.strip() for h in v.split(",") if h.strip()]
        return v

    @field_validator("stage_endpoint", "stage_user", "stage_password", mode="before")
    @classmethod
    def _empty_is_unset(cls, v: object) -> object:
        return None if v == "" else v  # (docker-compose passes an unset variable as "")

    @field_validator("plc_users", mode="before")
    @classmethod
    def _users(cls, v: object) -> object:
        if not isinstance(v, str):
            return v
        users: dict[str, str] = {}
        for pair in filter(None, (p.strip() for p in v.split(","))):
            name, sep, password = pair.partition(":")
            if not sep or not name.strip() or not password:
                raise ValueError("plc_users: name:password pairs separated by commas")
            users[name.strip()] = password
        return users

    @field_validator("api_token")
    @classmethod
    def _token_not_empty(cls, v: str | None) -> str | None:
        if v is not None and not v.strip():
            raise ValueError("api_token: an empty token is not 'auth off': unset "
                             "SEAMTEACH_API_TOKEN, or set a token")
        return v

    @model_validator(mode="after")
    def _token_beyond_loopback(self) -> Settings:
        if self.host not in LOOPBACK and not self.api_token:
            raise ValueError(f"host {self.host!r} is reachable from other machines: set "
                             "SEAMTEACH_API_TOKEN (every control then needs it)")
        return self

    @property
    def database(self) -> str:
        return self.database_url or f"sqlite:///{(self.data_dir / 'seamteach.db').resolve()}"

    @property
    def calibration_file(self) -> Path:
        return self.calibration_path or self.data_dir / "calibration.json"

    @property
    def pki_dir(self) -> Path:
        """seamteach's OPC UA certificate (own/) and the PLCs' it trusts (trusted/)."""
        return self.data_dir / "pki"

    @property
    def recordings_dir(self) -> Path:
        return self.data_dir / "recordings"
