"""What the console asks of the server: the engine's state and the operations on saved
paths. The backend implements it (``backend.console.bridge``) over the same engine,
request models and database as the REST API; tests implement it with fakes. The console
imports neither the backend nor the simulator: what it gets back are the core's data
types or the shapes below. Errors are exceptions whose message is shown to the operator
as it is."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from core.formats.calibfile import Calibration
from core.formats.pathfile import ProcessedPath
from core.teach.compare import Comparison
from core.teach.preview import PreviewState
from core.teach.session import SessionState
from core.teach.truth import TruePart

#: the request models whose fields the console edits (their JSON schemas give the
#: defaults and ranges: ``POST /api/teach/start``, the export options, ``PUT /api/cell``)
Model = Literal["start", "export", "cell", "camera"]


class ProgramPreview(Protocol):
    """What an export would write: ``filename``, ``notes``, ``summary``, ``head`` (the
    first lines) and the targets in the workpiece frame: ``p_work`` M×3 (mm), ``q_wxyz``
    M×4, ``exact`` M (exact stop)."""

    filename: str
    notes: Sequence[str]
    summary: Mapping[str, float]
    head: Sequence[str]
    p_work: NDArray[np.float64]
    q_wxyz: NDArray[np.float64]
    exact: NDArray[np.bool_]
    #: the program check on the cell's robot (None: no robot, or not its format)
    check: Any


class SavedPath(Protocol):
    """One saved path as listed: database id, name, points, length (mm)."""

    @property
    def id(self) -> int: ...

    @property
    def name(self) -> str: ...

    @property
    def points(self) -> int: ...

    @property
    def length_mm(self) -> float: ...


def path_label(path: SavedPath) -> str:
    """How a saved path is named in the dropdowns."""
    return f"#{path.id} {path.name} ({path.points} pts, {path.length_mm:.0f} mm)"


class Download(Protocol):
    """A program written for download."""

    @property
    def filename(self) -> str: ...

    @property
    def content(self) -> bytes: ...

    @property
    def notes(self) -> Sequence[str]: ...


class ConsoleActions(Protocol):
    # -- the engine ---------------------------------------------------------------
    def session(self) -> tuple[int, SessionState | None]:
        """(generation, newest state): the generation counts sessions."""

    def preview(self) -> PreviewState | None:
        """The idle sensor's newest frames (None without a preview)."""

    def preparing(self) -> str:
        """While the vision kernels are being prepared (a first run), how far it is
        ("preparing the vision kernels 12/73"): no session starts until then; else ""."""

    def workpiece(self) -> TruePart | None:
        """The true shape of the part under the sensor, where it is known (a simulated
        part); None for real parts."""

    def calibration(self) -> Calibration: ...

    def schema(self, model: Model) -> dict[str, Any]:
        """The JSON schema of a request model (defaults and ranges of its fields)."""

    def start(self, request: Mapping[str, Any]) -> None:
        """Start teaching: ``request`` as ``POST /api/teach/start`` takes it (errors name
        the field)."""

    def prepare(self, request: Mapping[str, Any]) -> None:
        """The start the operator has set up (``request`` as for :meth:`start`): the
        server may build it ahead (the simulated twin) so that the start is quick; a
        request it would refuse prepares nothing."""

    def stop(self) -> None: ...

    # -- choices ------------------------------------------------------------------
    def cameras(self) -> Any:
        """The cameras found (``.cameras``: serial, model, emulated), ``.reason`` when
        none can be, and the ``.selected`` camera's settings (``GET /api/cameras``)."""
        ...

    def select_camera(self, settings: Mapping[str, Any] | None) -> None:
        """Show this camera (serial, exposures, gain) in the idle preview; None: the
        simulated twin. Refused while a session runs."""
        ...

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

    def paths(self) -> Sequence[SavedPath]: ...

    def path(self, path_id: int) -> ProcessedPath: ...

    def delete(self, path_id: int) -> None: ...

    def export(self, path_id: int, fmt: str, options: dict[str, Any]) -> Download: ...

    def preview_export(self, path_id: int, fmt: str, options: dict[str, Any]
                       ) -> ProgramPreview: ...

    def check_export(self, path_id: int, fmt: str, options: dict[str, Any],
                     robot: str | None = None) -> Any:
        """The program check (``GET /api/paths/{id}/export/check``): ``.report()`` its
        JSON model, ``.check`` the samples, joints and flags, ``.arm_work_mm()`` the arm
        along the motion, ``.model`` the robot (``mesh_urdf``, ``mesh_file``,
        ``T_base_mesh``) and ``.T_work_base``."""

    # -- the robot cell ---------------------------------------------------------------
    def cell(self) -> Any:
        """The stored cell setup: ``version`` and ``setup`` (its fields as in
        ``GET /api/cell``)."""

    def put_cell(self, setup: dict[str, Any]) -> Any:
        """Store a new version of the cell setup (errors name the field)."""

    def compare(self, reference: int, other: int) -> Comparison: ...

    # -- the stage over OPC UA -------------------------------------------------------
    def stage(self) -> Any:
        """The link to the cell's PLC, as ``GET /api/stage`` answers it (``configured``,
        ``endpoint``, ``security``, ``connected``, ``fault``, ``error``, positions,
        latencies, ``certificate`` and whether it is trusted)."""

    def stage_connect(self) -> Any:
        """Connect to the PLC (again after a fault); errors name the endpoint, node or
        setting."""

    def stage_trust(self, certificate: str) -> Any:
        """Trust the certificate the PLC presented (its thumbprint), then connect."""

    def plc_server(self) -> Any:
        """seamteach's OPC UA server for the PLC, as ``GET /api/plc`` answers it
        (``serving``, ``endpoint``, the job's ``state`` and ``error``, ``clients``)."""

    # -- joint inspection ---------------------------------------------------------------
    def specs(self) -> Sequence[Any]:
        """The stored joint specifications, newest version of each (``GET /api/specs``:
        ``id``, ``name``, ``version``, ``spec``)."""
        ...

    def save_spec(self, spec: Mapping[str, Any], new: bool) -> Any:
        """Store ``spec`` (``POST /api/specs``'s body) as a new specification (``new``) or
        as the next version of the one of its name; errors name the field."""
        ...

    def choose_spec(self, path_id: int, spec_id: int | None) -> None:
        """Judge this part by the stored version ``spec_id`` by default."""

    def inspect(self, path_id: int | None, request: Mapping[str, Any]) -> Any:
        """The inspection report (``GET /api/paths/{id}/inspection``'s model) of a saved
        path, or of the current session's path (``path_id`` None); ``request``: its query
        options (errors name the field)."""
        ...

    def spc(self, path_id: int, request: Mapping[str, Any]) -> Any:
        """The SPC of the parts sharing this path's seam (``GET /api/paths/{id}/spc``'s
        model: ``parts``, ``charts`` with values, limits and Cpk)."""
        ...

    # -- calibration ----------------------------------------------------------------------
    def capture_open(self, board: str, square_mm: float, step: str = "intrinsics",
                     source: str = "simulated") -> dict[str, Any]:
        """Open a guided capture of one step (intrinsics, laser, stage, robot) on the
        simulated sensor or the selected camera: its status (``GET
        /api/calibration/captures/{id}``)."""
        ...

    def capture_view(self, capture_id: int, given: Mapping[str, Any] | None = None
                     ) -> tuple[dict[str, Any], Any, Any, Any]:
        """The next view, with ``given`` (``POST …/views``'s fields: the stage position,
        the tool point): (status, image H×W uint8, corners N×2 px or None, the laser
        image or None)."""
        ...

    def capture_poses(self, capture_id: int, document: Any) -> dict[str, Any]:
        """The robot's pose file for the views (``PUT …/poses``): the status."""
        ...

    def capture_solve(self, capture_id: int, method: str = "park") -> dict[str, Any]:
        """Solve the step (``POST …/solve``'s answer: a new version, not active)."""
        ...

    def calibration_versions(self, limit: int = 50) -> list[dict[str, Any]]:
        """The calibration history, newest first (``GET /api/calibration/versions``'s
        items: version, created, author, note, active, quality)."""
        ...

    def calibration_version(self, version: int) -> dict[str, Any]:
        """One version with its ``change`` against the one in use."""
        ...

    def activate_calibration(self, version: int) -> None:
        """Make this calibration version the one in use (refused while a session runs)."""

    def report(self, path_id: int, request: Mapping[str, Any], fmt: str) -> Download:
        """The report file (pdf, html, csv) of a saved path."""
        ...
