"""*Cell*: the robot cell the programs are written for — tool TCP and mass, the work
object, the home joints, the approach speed, the robot — stored as versions on the
server; and the stage's link to the cell's PLC over OPC UA (endpoint, security,
connected, position, ready, fault, latency, the PLC's certificate to trust)."""

from __future__ import annotations

from typing import Any

import viser

from frontend.fields import number_field, set_value
from frontend.tabhost import TabHost

NO_ROBOT = "none"
ROBOT_CHOICES = (NO_ROBOT, "ur5e", "ur10e", "kr16_2", "irb140", "urdf")


class CellTab:
    def __init__(self, panel: TabHost) -> None:
        self.panel = panel
        gui, guard = panel.gui, panel.guard
        self.version = gui.add_markdown("")
        self.tcp_xyz = gui.add_vector3("Tool TCP (mm)", (0.0, 0.0, 300.0), step=0.1)
        self.tcp_rpy = gui.add_vector3("Tool TCP rx ry rz (°)", (0.0, 0.0, 0.0), step=0.1)
        cell = panel.actions.schema("cell")
        self.tool_mass = number_field(gui, "Tool mass (kg)", cell, "tool.mass_kg", 0.1)
        self.tool_number = number_field(gui, "Tool number", cell, "tool.number", 1)
        self.wobj_xyz = gui.add_vector3("Work object (mm)", (0.0, 0.0, 0.0), step=0.1)
        self.wobj_rpy = gui.add_vector3("Work object rx ry rz (°)", (0.0, 0.0, 0.0), step=0.1)
        self.wobj_number = number_field(gui, "User frame number", cell,
                                        "work_object.number", 1)
        self.home = gui.add_text("Home joints (°, 6 or empty)", "")
        self.approach_speed = number_field(gui, "Approach speed (mm/s)", cell,
                                           "approach_speed_mm_s", 1.0)
        self.robot = gui.add_dropdown("Robot", ROBOT_CHOICES, initial_value=NO_ROBOT,
                                      hint="checked before export; its arm configuration "
                                           "is written into the program")
        self.apply = gui.add_button("Save cell setup", icon=viser.Icon.DEVICE_FLOPPY)
        self.apply.on_click(guard(self.on_apply))
        self.show(panel.actions.cell())
        gui.add_markdown("**Stage over OPC UA**")
        self.stage_info = gui.add_markdown("")
        self.stage_connect = gui.add_button("Connect stage", icon=viser.Icon.PLUG_CONNECTED,
                                            hint="connect to the PLC (again after a fault)")
        self.stage_connect.on_click(guard(self.on_connect))
        self.stage_trust = gui.add_button("Trust the PLC's certificate", visible=False,
                                          icon=viser.Icon.SHIELD_CHECK, color="orange",
                                          hint="only after checking its thumbprint on the "
                                               "PLC")
        self.stage_trust.on_click(guard(self.on_trust))
        gui.add_markdown("**seamteach's OPC UA server for the PLC**")
        self.plc_info = gui.add_markdown("")
        self.sync_stage()

    def sync_stage(self) -> None:
        """The link's state (each refresh: a fault shows at once)."""
        st = self.panel.actions.stage()
        self.panel.set_text(self.stage_info, "stage", stage_markdown(st), urgent=True)
        self.stage_trust.visible = bool(st.certificate) and not st.certificate_trusted
        self.stage_connect.disabled = not st.configured
        plc = self.panel.actions.plc_server()
        self.panel.set_text(self.plc_info, "plc-server", plc_markdown(plc), urgent=True)

    def on_connect(self, event: viser.GuiEvent) -> None:
        st = self.panel.actions.stage_connect()
        self.sync_stage()
        self.panel.notify(event.client, "Stage connected", st.endpoint)

    def on_trust(self, event: viser.GuiEvent) -> None:
        st = self.panel.actions.stage()
        self.panel.ask("Trust the PLC's certificate?",
                       f"The PLC at {st.endpoint} presents the certificate  \n"
                       f"`{st.certificate}`  \nTrust it only if this is the thumbprint "
                       "its engineering tool shows.",
                       [("Trust", "orange", lambda e: self._trusted(e, st.certificate))])

    def _trusted(self, event: Any, certificate: str) -> None:
        self.panel.actions.stage_trust(certificate)
        self.sync_stage()
        self.panel.notify(getattr(event, "client", None), "Certificate trusted",
                          "the stage is connected")

    def show(self, current: Any) -> None:
        """The stored cell setup in the fields."""
        c = current.setup
        self.version.content = f"cell setup version {current.version}" + (
            " (built-in default)" if current.version == 0 else "")
        set_value(self.tcp_xyz, tuple(c.tool.tcp.position_mm))
        set_value(self.tcp_rpy, tuple(c.tool.tcp.rpy_deg))
        set_value(self.tool_mass, c.tool.mass_kg)
        set_value(self.tool_number, c.tool.number)
        set_value(self.wobj_xyz, tuple(c.work_object.pose.position_mm))
        set_value(self.wobj_rpy, tuple(c.work_object.pose.rpy_deg))
        set_value(self.wobj_number, c.work_object.number)
        set_value(self.home, "" if c.home_joints_deg is None else ", ".join(
            f"{v:g}" for v in c.home_joints_deg))
        set_value(self.approach_speed, c.approach_speed_mm_s)
        set_value(self.robot, c.robot.model or NO_ROBOT)

    def on_apply(self, event: viser.GuiEvent) -> None:
        actions = self.panel.actions
        setup = actions.cell().setup.model_dump(mode="json")
        home = self.home.value.strip()
        try:
            joints = None if not home else [float(v) for v in home.replace(",", " ").split()]
        except ValueError:
            raise ValueError("home joints: 6 numbers (degrees) or empty") from None
        setup["tool"].update(tcp={"position_mm": list(self.tcp_xyz.value),
                                  "rpy_deg": list(self.tcp_rpy.value)},
                             mass_kg=float(self.tool_mass.value),
                             number=int(self.tool_number.value))
        setup["work_object"] = {"pose": {"position_mm": list(self.wobj_xyz.value),
                                         "rpy_deg": list(self.wobj_rpy.value)},
                                "number": int(self.wobj_number.value)}
        setup["home_joints_deg"] = joints
        setup["approach_speed_mm_s"] = float(self.approach_speed.value)
        setup["robot"]["model"] = "" if self.robot.value == NO_ROBOT else self.robot.value
        saved = actions.put_cell(setup)
        self.show(saved)
        self.panel.notify(event.client, "Cell setup saved", f"version {saved.version}")


def _mm(v: float | None) -> str:
    return "—" if v is None else f"{v:.3f} mm"


def stage_markdown(st: Any) -> str:
    """The stage link's state as the Cell tab shows it (what to do on a fault)."""
    if not st.configured:
        return f"*{st.error}*"
    lines = [f"`{st.endpoint}` ({st.security.replace('_', ' & ')})"]
    if st.connected:
        state = "**fault**" if st.fault else "ready" if st.ready else "connected, not ready"
        lines.append(f"{state}; cross {_mm(st.cross_mm)}, travel {_mm(st.travel_mm)}"
                     + ("; **E-stop**" if st.estop else "") + ("" if st.homed
                                                               else "; not homed"))
        if st.latency_median_ms is not None:
            lines.append(f"frame → setpoint {st.latency_median_ms:.1f} ms median, "
                         f"{st.latency_p99_ms:.1f} ms p99")
    else:
        lines.append("not connected")
    if st.fault:
        lines.append(f"**{st.fault}** — Connect stage again once it is cleared")
    if st.error:
        lines.append(f"**{st.error}**")
    if st.certificate:
        how = "trusted" if st.certificate_trusted else "**not trusted**"
        lines.append(f"certificate `{st.certificate[:23]}…` {how}"
                     + (f" (trusted before: `{st.certificate_pinned[:23]}…`)"
                        if st.certificate_pinned and not st.certificate_trusted else ""))
    return "  \n".join(lines)


def plc_markdown(plc: Any) -> str:
    """seamteach's OPC UA server for the PLC as the Cell tab shows it."""
    if not plc.serving:
        return "*not served: set SEAMTEACH_PLC_SERVER_PORT (docs/cell.md)*"
    error = f"  \n**{plc.error}** — the PLC acknowledges it (Acknowledge)" if plc.error \
        else ""
    return (f"`{plc.endpoint}`: job **{plc.state}**, {plc.jobs} job(s), "
            f"{plc.clients} client(s) connected{error}")
