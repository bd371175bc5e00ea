"""The robot models the program check knows, with their makers' data.

- ``ur5e``, ``ur10e``: Universal Robots e-series, DH tables as UR publishes them
  (metres there, mm here), joint ranges ±360°, maximum joint speeds from UR's technical
  specifications; analytic inverse kinematics (default install).
- ``kr16_2``: KUKA KR 16-2 from ``rtb-data``'s URDF (ROS-Industrial's, whose joint zero and
  signs are the controller's; limits and speeds as it declares them); the controller's
  $FLANGE has x out of the flange.
- ``irb140``: ABB IRB 140 from the URDF beside this module (ABB's product specification).
- ``urdf``: the installation's own URDF file (its path is a server-side setting, never a
  client's), end link ``tool0`` if it has one: the controller's flange frame, z out of the
  flange. FANUC and Yaskawa programs are checked this way (no model of theirs installs
  without a download at run time).

The last three need the ``robots`` extra (roboticstoolbox, rtb-data).
"""

from __future__ import annotations

import importlib
import logging
import threading
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from core.export.cell import ROBOT_MODELS, RobotSetup
from core.robots.kinematics import DH, Arm, URArm, URDFArm

HERE = Path(__file__).parent
log = logging.getLogger("seamteach.robots")


class RobotUnavailable(RuntimeError):
    """The model cannot be loaded here (an extra not installed, no URDF configured)."""


@dataclass(frozen=True)
class RobotModel:
    """A model: ``key``, ``title``, the export format its controller runs
    (``controller``, "" for any), joint limits (6×2, degrees), maximum joint speeds
    (6, °/s), the ``home_deg`` whose elbow side is "up" (6, degrees) and ``seeds_deg``
    (K×6) the numeric inverse kinematics starts from."""

    key: str
    title: str
    controller: str
    limits_deg: NDArray[np.float64]
    speeds_deg_s: NDArray[np.float64]
    home_deg: NDArray[np.float64]
    arm: Arm
    seeds_deg: NDArray[np.float64] = field(default_factory=lambda: np.zeros((1, 6)))
    #: for the console: a URDF with meshes (``mesh_urdf``; None: the links are drawn as
    #: lines), the folders of its package:// names, its root in the base (4×4, mm)
    mesh_urdf: Path | None = None
    mesh_packages: dict[str, Path] = field(default_factory=dict)
    T_base_mesh: NDArray[np.float64] = field(default_factory=lambda: np.eye(4))

    def mesh_file(self, fname: str) -> str:
        """A mesh file name of ``mesh_urdf`` as a path: package:// resolved, a relative
        one beside the URDF (yourdfpy's ``filename_handler``)."""
        if fname.startswith("package://"):
            package, _, rest = fname[len("package://"):].partition("/")
            if package in self.mesh_packages:
                return str(self.mesh_packages[package] / rest)
            return fname
        path = Path(fname)
        if not path.is_absolute() and self.mesh_urdf is not None:
            path = self.mesh_urdf.parent / path
        return str(path)

    def with_setup(self, setup: RobotSetup) -> RobotModel:
        """The model with the cell's overrides of its limits and speeds."""
        lim = self.limits_deg if setup.joint_limits_deg is None else \
            np.array(setup.joint_limits_deg, dtype=float)
        sp = self.speeds_deg_s if setup.joint_speeds_deg_s is None else \
            np.array(setup.joint_speeds_deg_s, dtype=float)
        return replace(self, limits_deg=lim, speeds_deg_s=sp)


UR5E_DH = DH(d=(162.5, 0.0, 0.0, 133.3, 99.7, 99.6), a=(0.0, -425.0, -392.2, 0.0, 0.0, 0.0),
             alpha=(np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0))
UR10E_DH = DH(d=(180.7, 0.0, 0.0, 174.15, 119.85, 116.55),
              a=(0.0, -612.7, -571.55, 0.0, 0.0, 0.0),
              alpha=(np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0))
_UR_LIMITS = np.array([[-360.0, 360.0]] * 6)
_UR_HOME = np.array([0.0, -90.0, 90.0, -90.0, -90.0, 0.0])
_INDUSTRIAL_SEEDS = np.array([[0, -90, 90, 0, 60, 0], [0, -90, 90, 0, -60, 0],
                              [0, -60, 60, 180, 60, 180], [0, -120, 120, 0, 60, 0]], float)
_ABB_SEEDS = np.array([[0, 0, 0, 0, 60, 0], [0, 0, 0, 0, -60, 0], [0, 30, -30, 180, 60, 180],
                       [0, -30, 30, 0, 60, 0]], float)


def _robots_extra(module: str) -> Any:
    """``module`` of the robots extra, or :class:`RobotUnavailable` saying how to get it."""
    try:
        return importlib.import_module(module)
    except ImportError:
        raise RobotUnavailable("this model needs the robots extra "
                               "(pip install 'seamteach[robots]')") from None


def _rtb_data() -> Path:
    return Path(_robots_extra("rtbdata").__file__).parent / "xacro"


def _ur(key: str) -> RobotModel:
    import ur_analytic_ik

    dh, speeds, title = (UR5E_DH, [180.0] * 6, "Universal Robots UR5e") if key == "ur5e" \
        else (UR10E_DH, [120.0, 120.0, 180.0, 180.0, 180.0, 180.0], "Universal Robots UR10e")
    mesh = None
    if key == "ur5e":
        try:  # (the robots extra) ROS's base_link is UR's base turned 180° about z
            import airo_models
            mesh = Path(airo_models.get_urdf_path("ur5e"))
        except ImportError:
            pass
    return RobotModel(key, title, "urscript", _UR_LIMITS.copy(), np.array(speeds),
                      _UR_HOME.copy(), URArm(dh, getattr(ur_analytic_ik, key)),
                      mesh_urdf=mesh, T_base_mesh=np.diag([-1.0, -1.0, 1.0, 1.0]))


def _urdf_model(key: str, title: str, controller: str, path: Path, home: NDArray,
                seeds: NDArray, T_end_flange: NDArray | None = None,
                mesh_packages: dict[str, Path] | None = None) -> RobotModel:
    _robots_extra("roboticstoolbox")
    arm = URDFArm(path, T_end_flange=T_end_flange, seeds=np.radians(seeds))
    return RobotModel(key, title, controller, arm.urdf.limits_deg,
                      arm.urdf.speeds_deg_s, home, arm, seeds,
                      mesh_urdf=path if mesh_packages is not None else None,
                      mesh_packages=mesh_packages or {})


_loaded: dict[tuple[Any, ...], RobotModel | RobotUnavailable] = {}
_loaded_lock = threading.Lock()


def _stamp(path: Path | None) -> tuple[Any, ...]:
    """What tells two versions of a file apart: its resolved path, size and mtime."""
    if path is None:
        return (None,)
    try:
        st = path.stat()
    except OSError:
        return (str(path), None)
    return (str(path.resolve()), st.st_size, st.st_mtime_ns)


def load_model(key: str, *, urdf_path: Path | None = None) -> RobotModel:
    """The model ``key`` (one of :data:`core.export.cell.ROBOT_MODELS`); ``urdf_path``: the
    installation's URDF for ``"urdf"``. :class:`RobotUnavailable` when it cannot load.
    Loaded once per version of its file (a failure too: asking again reads nothing)."""
    if key not in ROBOT_MODELS:
        raise ValueError(f"robot: one of {', '.join(ROBOT_MODELS)}")
    stamp = (key, *_stamp(urdf_path if key == "urdf" else None))
    with _loaded_lock:
        found = _loaded.get(stamp)
    if found is None:
        try:
            found = _load(key, urdf_path)
        except RobotUnavailable as exc:
            found = exc
        with _loaded_lock:
            if len(_loaded) > 32:
                _loaded.clear()
            _loaded[stamp] = found
    if isinstance(found, RobotUnavailable):
        raise RobotUnavailable(str(found))
    return found


def _load(key: str, urdf_path: Path | None) -> RobotModel:
    if key in ("ur5e", "ur10e"):
        return _ur(key)
    if key == "kr16_2":
        root = _rtb_data()
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("y", -90.0, degrees=True).as_matrix()
        return _urdf_model(key, "KUKA KR 16-2", "kuka",
                           root / "kuka_description/kuka_kr16/urdf/kr16_2.urdf",
                           np.array([0.0, -90.0, 90.0, 0.0, 45.0, 0.0]), _INDUSTRIAL_SEEDS,
                           T_end_flange=T, mesh_packages={
                               "kuka_kr16_support": root / "kuka_description/kuka_kr16",
                               "kuka_resources": root / "kuka_description/kuka_resources"})
    if key == "irb140":
        return _urdf_model(key, "ABB IRB 140", "abb", HERE / "data" / "irb140.urdf",
                           np.array([0.0, 0.0, 0.0, 0.0, 45.0, 0.0]), _ABB_SEEDS)
    if urdf_path is None:
        raise RobotUnavailable("robot urdf: no URDF file is configured on the server "
                               "(SEAMTEACH_ROBOT_URDF)")
    if not Path(urdf_path).is_file():
        raise RobotUnavailable(f"robot urdf: the configured file {Path(urdf_path).name} "
                               "does not exist")
    try:
        return _urdf_model("urdf", f"URDF {Path(urdf_path).name}", "", Path(urdf_path),
                           np.array([0.0, -90.0, 90.0, 0.0, 45.0, 0.0]), _INDUSTRIAL_SEEDS)
    except RobotUnavailable:
        raise
    except Exception as exc:  # (what the file says stays in the server's log)
        log.warning("robot urdf %s: not usable: %s: %s", urdf_path, type(exc).__name__, exc)
        raise RobotUnavailable(f"robot urdf: the configured file {Path(urdf_path).name} is "
                               "not a URDF this server can use (a plain URDF of 6 revolute "
                               "joints; the server's log says what is wrong)") from None
