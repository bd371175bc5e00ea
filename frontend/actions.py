"""What the console asks of the server: the engine's state and the operations on saved
paths. The backend implements it (``backend.console_bridge``) over the same engine and
database as the REST API; tests implement it with fakes. Errors are exceptions whose
message is shown to the operator as it is."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

from core.calibfile import Calibration
from core.compare import Comparison
from core.path import ProcessedPath
from core.session import SessionState
from core.sim.live import LiveState
from core.sim.workpieces import Workpiece


@dataclass(frozen=True)
class SavedPath:
    """One saved path as listed: database id, name, points, length (mm)."""

    id: int
    name: str
    points: int
    length_mm: float

    @property
    def label(self) -> str:
        return f"#{self.id} {self.name} ({self.points} pts, {self.length_mm:.0f} mm)"


@dataclass(frozen=True)
class StartOptions:
    """A teaching start as the panel asks for it (see ``POST /api/teach/start``)."""

    kind: str = "simulated"  # "simulated" | "recording" | "camera"
    workpiece: str = "saddle"
    recording: str = ""
    cti_file: str = ""
    device: int = 0
    speed_mm_min: float = 2300.0


@dataclass(frozen=True)
class Download:
    filename: str
    content: bytes
    notes: tuple[str, ...] = ()


class ConsoleActions(Protocol):
    # -- the engine ---------------------------------------------------------------
    def session(self) -> tuple[int, SessionState | None]:
        """(generation, newest state): the generation counts sessions."""

    def preview(self) -> LiveState | None:
        """The idle sensor's newest frames (None without a preview)."""

    def workpiece(self) -> Workpiece | None:
        """The simulated workpiece under the sensor now (None for real parts)."""

    def calibration(self) -> Calibration: ...

    def start(self, options: StartOptions) -> None: ...

    def stop(self) -> None: ...

    # -- choices ------------------------------------------------------------------
    def workpieces(self) -> list[str]: ...

    def recordings(self) -> list[str]: ...

    def formats(self) -> dict[str, str]:
        """Export formats: key → title."""

    # -- saved paths --------------------------------------------------------------
    def save(self, name: str, replace: bool = False) -> SavedPath:
        """Save the session's path as ``name``; a used name is refused unless
        ``replace`` (then that path takes the new points)."""

    def path_named(self, name: str) -> tuple[SavedPath | None, str]:
        """(the saved path of that name or None, a free name like it)."""

    def paths(self) -> list[SavedPath]: ...

    def path(self, path_id: int) -> ProcessedPath: ...

    def delete(self, path_id: int) -> None: ...

    def export(self, path_id: int, fmt: str, options: dict[str, Any]) -> Download: ...

    def preview_export(self, path_id: int, fmt: str, options: dict[str, Any]) -> Any:
        """What the export would write: ``filename``, ``notes``, ``summary``, ``head`` (the
        first lines) and ``frames`` (the targets: position_mm, quaternion_wxyz, exact;
        workpiece frame)."""

    # -- the robot cell ---------------------------------------------------------------
    def cell(self) -> Any:
        """The stored cell setup: ``version`` and ``setup`` (its fields as in
        ``GET /api/cell``)."""

    def put_cell(self, setup: dict[str, Any]) -> Any:
        """Store a new version of the cell setup (errors name the field)."""

    def compare(self, reference: int, other: int) -> Comparison: ...
