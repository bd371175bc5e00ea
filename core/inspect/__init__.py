"""Joint inspection: is the seam weldable as fitted up? The joint specification (limits
as ISO 5817 writes them, presets) and the verdict per point and per seam."""

from core.inspect.path import PathInspection, arc_length_mm, inspect_path
from core.inspect.spc import ControlChart, individuals_chart
from core.inspect.spec import JointSpec, Limit, SpecError, iso5817_misalignment, laser_butt_window
from core.inspect.verdict import (
    FAIL,
    NOT_MEASURED,
    PASS,
    STATES,
    OutOfWindow,
    QuantityVerdict,
    SeamVerdict,
    Uncertainty,
    inspect_seam,
)

__all__ = ["FAIL", "NOT_MEASURED", "PASS", "STATES", "ControlChart", "JointSpec", "Limit",
           "OutOfWindow", "PathInspection", "QuantityVerdict", "SeamVerdict", "SpecError",
           "Uncertainty", "arc_length_mm", "individuals_chart", "inspect_path", "inspect_seam",
           "iso5817_misalignment", "laser_butt_window"]
