"""One style for every parameter set: each field declared once (``core.bounds``: default,
unit, range, doc), checked where the set is made (a value out of range is refused naming
it, whoever sets it: code, REST, the batch's ``--set``), and ``docs/parameters.md``
generated from the declarations."""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import pytest

from backend.cli.parameters import SETS, page
from calibration.intrinsics import IntrinsicsParams
from core.archive.reteach import apply_overrides
from core.export import ExportOptions
from core.sim.render import RenderParams
from core.teach.path import PathParams
from core.teach.session import TeachParams
from core.teach.tracking import TrackingParams
from core.vision.fusion import FusionParams
from core.vision.groove import GrooveParams
from core.vision.laser import StripeParams

ROOT = Path(__file__).resolve().parents[1]
PARAMETER_SETS = [GrooveParams, StripeParams, FusionParams, TrackingParams, PathParams,
                  TeachParams, ExportOptions, IntrinsicsParams, RenderParams]


def test_the_page_is_generated_from_the_declarations():
    written = (ROOT / "docs" / "parameters.md").read_text()
    assert written == page() + "\n", "docs/parameters.md: run `seamteach parameters -o " \
        "docs/parameters.md`"


@pytest.mark.parametrize("cls", PARAMETER_SETS, ids=lambda c: c.__name__)
def test_every_field_is_declared_with_a_doc_and_numbers_with_a_range(cls):
    for f in dataclasses.fields(cls):
        assert f.metadata.get("doc"), f"{cls.__name__}.{f.name}: no doc"
        default = f.default if f.default is not dataclasses.MISSING else None
        if isinstance(default, int | float) and not isinstance(default, bool):
            assert "bounds" in f.metadata, f"{cls.__name__}.{f.name}: a number without range"


def _outside(b) -> float:
    return b.hi + abs(b.hi) + 1.0 if math.isfinite(b.hi) else (b.lo if b.lo_open else b.lo - 1)


@pytest.mark.parametrize("cls", PARAMETER_SETS, ids=lambda c: c.__name__)
def test_defaults_are_inside_and_a_value_outside_is_refused_naming_it(cls):
    cls()  # every default within its range
    for f in dataclasses.fields(cls):
        b = f.metadata.get("bounds")
        if b is None:
            continue
        bad = _outside(b)
        if isinstance(f.default, int):
            bad = math.floor(bad) if math.isfinite(b.hi) else math.ceil(bad) - 1
        with pytest.raises(ValueError, match=rf"^{f.name}: must be within"):
            cls(**{f.name: bad})
        with pytest.raises(ValueError, match=rf"^{f.name}: "):
            cls(**{f.name: math.nan})


def test_the_batch_setting_out_of_range_names_the_setting():
    with pytest.raises(ValueError, match=r"^--set groove.window: must be within \[1, 64\]"):
        apply_overrides(TeachParams(), {"groove.window": "0"})
    assert apply_overrides(TeachParams(), {"fusion.sigma_mm": "0.5"}).fusion.sigma_mm == 0.5


def test_one_suffix_rule():
    """``*Params`` an algorithm's settings, ``*Options`` one request's choices, ``Settings``
    the service's: no ``*Config`` or ``*Parameters`` class in the tree, and every
    parameter set of the page follows the rule."""
    names = set()
    for package in ("core", "calibration", "backend", "frontend"):
        for path in (ROOT / package).rglob("*.py"):
            names.update(re.findall(r"^class (\w+)\b", path.read_text(), re.M))
    odd = sorted(n for n in names if n.endswith(("Config", "Parameters", "Opts", "Cfg"))
                )
    assert odd == []
    assert all(cls.__name__.endswith(("Params", "Options")) for cls, _, _ in SETS)
