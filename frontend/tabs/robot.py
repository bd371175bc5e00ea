"""*Robot*: can the cell's robot run the program? The check of the *Export* tab's program
on a robot (the cell setup's, or one chosen here): the verdict, the worst margins, the
flagged stretches and a placement that removes them; the arm drawn in the scene along
the taught path (meshes where the model ships them), played or scrubbed, with the joint
angles and margins at the scrubber."""

from __future__ import annotations

import threading
import time
from typing import Any

import numpy as np
import viser

from core.robots.check import flag_names
from core.robots.sampling import KIND_NAMES
from frontend.fields import set_value
from frontend.tabhost import TabHost

CELL_ROBOT = "the cell setup's"
ROBOTS = (CELL_ROBOT, "ur5e", "ur10e", "kr16_2", "irb140", "urdf")
#: playback: the motion at this many times real time, at most this many poses a second
PLAY_SPEED, PLAY_RATE_HZ = 4.0, 10.0


class RobotTab:
    def __init__(self, panel: TabHost) -> None:
        self.panel = panel
        gui, guard = panel.gui, panel.guard
        self.robot = gui.add_dropdown("Robot", ROBOTS, initial_value=CELL_ROBOT)
        self.check = gui.add_button("Check the program", icon=viser.Icon.ROBOT,
                                    hint="the Export tab's format and options")
        self.check.on_click(guard(self.on_check))
        self.meshes = gui.add_checkbox("Arm meshes", True,
                                       hint="the maker's meshes where the model ships them")
        self.verdict = gui.add_markdown("")
        self.scrub = gui.add_slider("Along the program", min=0, max=1, step=1,
                                    initial_value=0, disabled=True)
        self.scrub.on_update(self.on_scrub)
        self.play = gui.add_button("Play", icon=viser.Icon.PLAYER_PLAY, disabled=True)
        self.play.on_click(guard(self.on_play))
        self.at = gui.add_markdown("")
        self.checked: Any = None
        self._playing = threading.Event()
        #: the thread stepping the arm while it plays (ended once paused)
        self.player: threading.Thread | None = None

    def enable(self, have_paths: bool) -> None:
        self.check.disabled = not have_paths

    def on_check(self, _: viser.GuiEvent) -> None:
        panel = self.panel
        chosen = panel.selected_path()
        fmt, options = panel.export_choice()
        robot = None if self.robot.value == CELL_ROBOT else self.robot.value
        checked = panel.actions.check_export(chosen.id, fmt, options, robot)
        self._playing.clear()
        self.checked = checked
        rep = checked.report()
        self.verdict.content = verdict_markdown(rep)
        c = checked.check
        mesh, T_work_mesh = None, None
        if self.meshes.value and checked.model.mesh_urdf is not None:
            mesh = _mesh(checked.model)
            T_work_mesh = checked.T_work_base @ checked.model.T_base_mesh
        with panel.lock:
            panel.scene.show_arm(checked.arm_work_mm(), c.sample_flags != 0, mesh=mesh,
                                 T_work_mesh=T_work_mesh, q_rad=np.radians(c.q_deg))
        self.scrub.max = max(1, len(c.samples) - 1)
        set_value(self.scrub, 0)
        self.scrub.disabled = self.play.disabled = False
        self.at.content = self.at_text(0)

    def on_scrub(self, _: viser.GuiEvent) -> None:
        if self.checked is None:
            return
        i = int(self.scrub.value)
        with self.panel.lock:
            self.panel.scene.pose_arm(i)
        self.at.content = self.at_text(i)

    def on_play(self, _: viser.GuiEvent) -> None:
        if self._playing.is_set():
            self._playing.clear()
            return
        self._playing.set()
        self.play.label, self.play.icon = "Pause", viser.Icon.PLAYER_PAUSE
        self.player = threading.Thread(target=self._play, name="robot-play", daemon=True)
        self.player.start()

    def _play(self) -> None:
        """Step the scrubber along the motion's times (``PLAY_SPEED``× real time)."""
        try:
            c = self.checked.check
            t = np.cumsum(c.samples.dt_s)
            i = int(self.scrub.value)
            if i >= len(t) - 1:
                i = 0
            start, t0 = time.monotonic(), t[i]
            while self._playing.is_set() and i < len(t) - 1:
                time.sleep(1.0 / PLAY_RATE_HZ)
                now = t0 + (time.monotonic() - start) * PLAY_SPEED
                i = min(len(t) - 1, int(np.searchsorted(t, now)))
                with self.panel.lock:
                    self.panel.scene.pose_arm(i)
                set_value(self.scrub, i)
                self.at.content = self.at_text(i)
        finally:
            self._playing.clear()
            self.play.label, self.play.icon = "Play", viser.Icon.PLAYER_PLAY

    def at_text(self, i: int) -> str:
        """The joint angles and margins at sample ``i``."""
        c = self.checked.check
        q = c.q_deg[i]
        head = (f"**{i + 1} / {len(c.samples)}** · {KIND_NAMES[int(c.samples.kind[i])]} · "
                f"{c.samples.s_mm[i]:.1f} mm along the seam")
        if not np.all(np.isfinite(q)):
            return head + "  \n**out of reach**"
        flags = ", ".join(f.replace("_", " ") for f in flag_names(int(c.sample_flags[i]))) \
            or "no flag"
        return (head + "  \njoints " + ", ".join(f"{v:.1f}" for v in q) + " °  \n"
                f"wrist {c.wrist_deg[i]:.1f}° · elbow {c.elbow_deg[i]:.1f}° · "
                f"shoulder {c.shoulder_mm[i]:.0f} mm · {flags}")


def verdict_markdown(rep: Any) -> str:
    """The check's report (``ProgramCheckReport``) as the tab's text."""
    w = rep.worst
    lines = [f"**{rep.title}**: " + ("the robot can run it" if rep.ok else
                                     "**flagged**: " + ", ".join(rep.flags)),
             f"cycle {rep.cycle_time_s:.1f} s (weld {rep.weld_time_s:.1f} s) · "
             f"{rep.samples} poses checked"]
    if w.wrist_deg is not None:
        lines.append(f"worst: wrist {w.wrist_deg:.1f}° · elbow {w.elbow_deg:.1f}° · shoulder "
                     f"{w.shoulder_mm:.0f} mm · limit {w.joint_limit_deg:.1f}° (J"
                     f"{w.joint_limit_joint}) · speed {100 * w.joint_speed_ratio:.0f} % (J"
                     f"{w.joint_speed_joint})")
    lines += [f"- {s.flag} {s.from_mm:.1f}–{s.to_mm:.1f} mm: {s.worst:g} {s.unit}"
              for s in rep.stretches[:8]]
    if len(rep.stretches) > 8:
        lines.append(f"- … {len(rep.stretches) - 8} more")
    if rep.suggestion is not None:
        g = rep.suggestion
        lines.append(f"suggestion: turn the work object {g.rotation_deg:+g}° about the "
                     f"vertical (work object {g.work_object_pose.position_mm} mm, "
                     f"{g.work_object_pose.rpy_deg}°): removes {', '.join(g.removes)}")
    if rep.configurations_written:
        lines.append("the export writes the checked arm configuration")
    return "  \n".join(lines)


_MESHES: dict[str, Any] = {}


def _mesh(model: Any) -> Any:
    """The model's URDF with meshes (yourdfpy, once per model); None without yourdfpy."""
    if model.key not in _MESHES:
        try:
            import yourdfpy
        except ImportError:
            return None
        _MESHES[model.key] = yourdfpy.URDF.load(str(model.mesh_urdf),
                                                filename_handler=model.mesh_file,
                                                load_meshes=True)
    return _MESHES[model.key]
