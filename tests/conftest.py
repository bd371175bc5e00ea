"""Shared fixtures: the simulator's rig and renderers (built once per session)."""

from __future__ import annotations

import os
from functools import cache
from pathlib import Path

import pytest

from core.sim.render import Renderer, RenderParams
from core.sim.rig import SimRig, default_rig
from core.sim.workpieces import make_workpiece
from tests.needs import missing

# pylon enumerates its camera emulation when this is set before its first enumeration (the
# camera tests run a recording through the real SDK: core/camera/emulation.py)
os.environ.setdefault("PYLON_CAMEMU", "1")

#: test files kept in the repository (a clone in an empty folder passes its tests)
DATA = Path(__file__).resolve().parent / "data"
#: a recording made by another tool (vendored as it was made: the reader takes it as is)
SAMPLE = DATA / "samples" / "recording-s-curve"


@cache
def renderer(name: str, noise: bool = True, gap: float = 0.06) -> Renderer:
    """A renderer of a built-in workpiece (cached: texture generation takes a second)."""
    return Renderer(default_rig(), make_workpiece(name, gap=gap), RenderParams(noise=noise))


@pytest.fixture(scope="session")
def rig() -> SimRig:
    return default_rig()


@pytest.fixture(scope="session")
def kernels_ready() -> None:
    """The compiled kernels loaded (compiled first on an empty cache): a test that
    measures the engine's own promptness waits for them, not on its order in the run."""
    from core.sim.kernels import warm_all

    warm_all()


@pytest.fixture(scope="session")
def sample_dir() -> Path:
    if not SAMPLE.is_dir():
        pytest.fail(f"the sample recording is missing: {SAMPLE}")
    return SAMPLE


#: the seed of the shared runs below: held out (the benches and every tuning used seeds
#: 0, 1 and 2), so that the guards on them test what the pages claim on data nobody tuned on
HELD_OUT_SEED = 7


@cache
def open_loop_frames(name: str) -> tuple:
    """All frames of an open-loop run over a workpiece, workpiece and noise of the held-out
    seed (cached per session)."""
    from core.sim.openloop import open_loop_run

    return tuple(open_loop_run(make_workpiece(name, seed=HELD_OUT_SEED), seed=HELD_OUT_SEED))


@cache
def closed_loop_run(name: str, seed: int = HELD_OUT_SEED):
    """A closed-loop teaching run over a built-in workpiece (cached per session):
    (workpiece, final SessionState, the session)."""
    from core.sim.source import SimulatedSource
    from core.teach.session import TeachingSession

    wp = make_workpiece(name, seed=seed)
    session = TeachingSession(SimulatedSource(wp, seed=seed))
    state = session.run()
    return wp, state, session


@pytest.fixture(scope="session")
def pylon():
    """pypylon (the ``basler`` extra), with pylon's camera emulation enumerated."""
    try:
        from pypylon import pylon as sdk
    except ImportError:
        missing("pypylon is not installed (pip install -e '.[basler]')")
    return sdk


@pytest.fixture(scope="session")
def camera_recording(tmp_path_factory) -> Path:
    """A simulated recording long enough to track and fuse (96 frames of the S-curve)."""
    from core.sim.record import record

    out = tmp_path_factory.mktemp("camera") / "s_curve"
    record(make_workpiece("s_curve"), out, frames=96, seed=3)
    return out


@pytest.hookimpl(trylast=True)
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The ``slow`` checks first, the rest in the random order (pytest-randomly's, which
    runs before): with ``-n`` the workers start the long ones at once instead of one of
    them finishing alone at the end."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)

