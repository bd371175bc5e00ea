"""*Cell*: the robot cell the programs are written for — tool TCP and mass, the work
object, the home joints, the approach speed, the robot — stored as versions on the
server."""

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
