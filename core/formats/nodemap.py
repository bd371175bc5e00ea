"""The node map of a stage driven over OPC UA (``seamteach-nodemap/1``, docs/formats.md):
which node of the PLC's address space plays each **role** — the travel axis' actual
position and velocity, the cross-axis correction, the travel command, the status bits,
the soft limits, the heartbeats and the position latched at each camera trigger.

A node is named by a NodeId (``ns=2;s=Stage.TravelPosition``, ``ns=3;i=1001``) or by a
browse path from the Objects folder (``2:Stage/2:TravelPosition``: namespace index, a
colon, the browse name; ``/`` between the steps), as the PLC's engineering tool shows it.
The node map is part of the cell setup and versioned with it; the roles and the value
type each one must have are :data:`ROLES` (checked against the server when connecting:
a wrong NodeId or type is named there)."""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Literal

from core.errors import FormatError, check_format_version
from core.formats.jsonvalues import text

FORMAT = "seamteach-nodemap/1"
FAMILY = "seamteach-nodemap"

#: who writes a role's node: the PLC, or seamteach
Writer = Literal["plc", "seamteach"]


@dataclass(frozen=True)
class Role:
    """One role of the node map: the value type (``Double``, ``Boolean``, ``UInt32``,
    ``String``), who writes it, the unit and what it means."""

    type: Literal["Double", "Boolean", "UInt32", "String"]
    writer: Writer
    unit: str
    doc: str
    required: bool = True


ROLES: dict[str, Role] = {
    "travel_position": Role("Double", "plc", "mm", "the travel axis' actual position (the "
                            "stage's sy, world frame)"),
    "travel_velocity": Role("Double", "plc", "mm/s", "the travel axis' actual velocity"),
    "cross_position": Role("Double", "plc", "mm", "the cross axis' actual position (sx)"),
    "cross_setpoint": Role("Double", "seamteach", "mm/s or mm", "the PI tracker's "
                           "correction: a velocity (``cross_mode`` velocity) or a position "
                           "setpoint of the cross axis, written every LED frame"),
    "travel_speed": Role("Double", "seamteach", "mm/s", "the travel speed commanded"),
    "travel_start": Role("Boolean", "seamteach", "", "true: travel at travel_speed"),
    "travel_stop": Role("Boolean", "seamteach", "", "true: stop both axes (a controlled "
                        "stop)"),
    "enable": Role("Boolean", "seamteach", "", "the drives enabled"),
    "ready": Role("Boolean", "plc", "", "the axes are enabled, homed and without fault"),
    "homed": Role("Boolean", "plc", "", "the axes are referenced"),
    "fault": Role("Boolean", "plc", "", "an axis fault (following error, soft limit, "
                  "drive fault, watchdog)"),
    "fault_text": Role("String", "plc", "", "what the fault is, as the PLC names it"),
    "estop": Role("Boolean", "plc", "", "the emergency stop is pressed (true)"),
    "travel_min": Role("Double", "plc", "mm", "the travel axis' soft limit, low"),
    "travel_max": Role("Double", "plc", "mm", "the travel axis' soft limit, high"),
    "cross_min": Role("Double", "plc", "mm", "the cross axis' soft limit, low"),
    "cross_max": Role("Double", "plc", "mm", "the cross axis' soft limit, high"),
    "heartbeat_out": Role("UInt32", "seamteach", "", "seamteach's heartbeat, counted up "
                          "every period: the PLC stops the axes when it stops"),
    "heartbeat_in": Role("UInt32", "plc", "", "the PLC's heartbeat, counted up every period: "
                         "seamteach ends the session when it stops"),
    "latch_counter": Role("UInt32", "plc", "", "counts the camera triggers; the latched "
                          "positions below are those of this trigger"),
    "latch_travel": Role("Double", "plc", "mm", "the travel position latched at the "
                         "camera's trigger (the encoder at the strobe)"),
    "latch_cross": Role("Double", "plc", "mm", "the cross position latched at the trigger"),
    # the simulated PLC's own (a real cell has none): the truth of its axis model
    "sim_true_travel": Role("Double", "plc", "mm", "simulation only: the travel axis' true "
                            "position at the latched trigger", required=False),
    "sim_true_cross": Role("Double", "plc", "mm", "simulation only: the cross axis' true "
                           "position at the latched trigger", required=False),
}

CrossMode = Literal["velocity", "position"]
_NODE_ID = re.compile(r"^(ns=\d{1,5};)?[isgb]=.+$")
_STEP = re.compile(r"^\d{1,5}:[^/:]{1,200}$")


def node_kind(name: str, where: str) -> Literal["node_id", "browse_path"]:
    """Is ``name`` a NodeId or a browse path (FormatError naming ``where`` if neither)?"""
    if _NODE_ID.match(name):
        return "node_id"
    steps = name.split("/")
    if steps and all(_STEP.match(s) for s in steps):
        return "browse_path"
    raise FormatError(f"{where}: {name!r} is neither a NodeId (ns=2;s=Stage.Position, "
                      "ns=3;i=1001) nor a browse path from Objects (2:Stage/2:Position)")


@dataclass(frozen=True, kw_only=True)
class NodeMap:
    """Each role's node (``nodes``: role → NodeId or browse path) and how the cross-axis
    correction is written (``cross_mode``: a velocity in mm/s or a position in mm)."""

    nodes: dict[str, str]
    cross_mode: CrossMode = "velocity"

    def __post_init__(self) -> None:
        missing = [r for r, spec in ROLES.items() if spec.required and r not in self.nodes]
        if missing:
            raise FormatError(f"nodes: no node for {', '.join(missing)}")
        unknown = sorted(set(self.nodes) - set(ROLES))
        if unknown:
            raise FormatError(f"nodes: unknown role(s) {', '.join(unknown)} (known: "
                              f"{', '.join(ROLES)})")
        for role, name in self.nodes.items():
            node_kind(name, f"nodes.{role}")
        if self.cross_mode not in ("velocity", "position"):
            raise FormatError("cross_mode: velocity or position")

    def to_dict(self) -> dict[str, Any]:
        return {"format": FORMAT, "cross_mode": self.cross_mode, "nodes": dict(self.nodes)}

    @classmethod
    def from_dict(cls, doc: Any, where: str = "node map") -> NodeMap:
        """Read a ``seamteach-nodemap/1`` document (FormatError naming the field)."""
        if not isinstance(doc, dict):
            raise FormatError(f"{where}: must be an object")
        check_format_version(doc.get("format"), FAMILY, 1, where)
        nodes = doc.get("nodes")
        if not isinstance(nodes, dict):
            raise FormatError(f"{where}: nodes: must be an object of role → node")
        named = {text(k, f"{where}: nodes", 100): text(v, f"{where}: nodes.{k}", 1000)
                 for k, v in nodes.items()}
        mode = doc.get("cross_mode", "velocity")
        try:
            return cls(nodes=named, cross_mode=mode)
        except FormatError as exc:
            raise FormatError(f"{where}: {exc}") from None


def default_node_map(namespace: int = 2) -> NodeMap:
    """The simulated PLC's node map (``seamteach sim-plc``): every role a variable of the
    object ``Stage`` under Objects, its browse name the role in CamelCase."""

    def camel(role: str) -> str:
        return "".join(part.capitalize() for part in role.split("_"))

    return NodeMap(nodes={role: f"{namespace}:Stage/{namespace}:{camel(role)}"
                          for role in ROLES})
