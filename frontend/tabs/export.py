"""*Export*: the robot program of the selected saved path — format, speed, torch angles,
approach, tolerances, arc on or a dry run; a preview (summary, notes, the first lines and
the torch frames in the scene) and the download."""

from __future__ import annotations

from typing import Any

import viser

from core.export.motion import summary_sentence
from frontend.actions import path_label
from frontend.fields import number_field, set_value
from frontend.tabhost import TabHost


class ExportTab:
    def __init__(self, panel: TabHost) -> None:
        self.panel = panel
        gui, actions, guard = panel.gui, panel.actions, panel.guard
        #: dropdown label → format key
        self.format_keys = {f"{title} ({key})": key for key, title in actions.formats().items()}
        labels = tuple(self.format_keys)
        self.format = gui.add_dropdown("Format", labels, initial_value=labels[0])
        export = actions.schema("export")
        self.tcp_speed = number_field(gui, "Speed (mm/s)", export, "speed_mm_s", 0.1)
        self.travel = number_field(gui, "Travel angle (°, push > 0)", export, "travel_deg", 0.5)
        self.work = number_field(gui, "Work angle (°)", export, "work_deg", 0.5)
        self.approach = number_field(gui, "Approach (mm)", export, "approach_mm", 1.0)
        self.tolerance = number_field(gui, "Position tolerance (mm)", export,
                                      "chord_tolerance_mm", 0.01)
        self.ori_tolerance = number_field(gui, "Orientation tolerance (°)", export,
                                          "orientation_tolerance_deg", 0.05)
        self.weld = gui.add_checkbox("Weld (arc on)", False,
                                     hint="off: a dry run, the arc stays off")
        self.preview = gui.add_button("Preview program", icon=viser.Icon.EYE)
        self.preview.on_click(guard(self.on_preview))
        self.download = gui.add_button("Download program", icon=viser.Icon.DOWNLOAD)
        self.download.on_click(guard(self.on_download))
        self.preview_text = gui.add_markdown("")

    def enable(self, have_paths: bool) -> None:
        for button in (self.preview, self.download):
            button.disabled = not have_paths

    def choose(self, key: str) -> None:
        """Select the format ``key`` (e.g. "kuka")."""
        set_value(self.format, next(label for label, k in self.format_keys.items()
                                    if k == key))

    def options(self) -> dict[str, Any]:
        """The export fields as the export request's options."""
        return {"speed_mm_s": float(self.tcp_speed.value),
                "travel_deg": float(self.travel.value), "work_deg": float(self.work.value),
                "approach_mm": float(self.approach.value),
                "chord_tolerance_mm": float(self.tolerance.value),
                "orientation_tolerance_deg": float(self.ori_tolerance.value),
                "weld": bool(self.weld.value)}

    def on_preview(self, _: viser.GuiEvent) -> None:
        panel = self.panel
        chosen = panel.selected_path()
        pv = panel.actions.preview_export(chosen.id, self.format_keys[self.format.value],
                                          self.options())
        s = pv.summary
        lines = [f"**{pv.filename}** · {path_label(chosen)}"]
        if s:
            lines.append(f"{summary_sentence(s)}  \n"
                         f"{s['length_mm']:.1f} mm · {s['duration_s']:.1f} s at "
                         f"{float(self.tcp_speed.value):g} mm/s · "
                         + ("**weld on**" if self.weld.value else "dry run"))
        if pv.check is not None:  # the cell's robot runs this format: its verdict
            c = pv.check
            lines.append(f"checked on **{c.title}**: " + (
                "the robot can run it" if c.ok else "**flagged** " + ", ".join(c.flags)
                + " (the Robot tab shows where)") + f" · cycle {c.cycle_time_s:.1f} s")
        lines += [f"- {n}" for n in pv.notes]
        self.preview_text.content = "  \n".join(lines) + "\n\n```\n" + "\n".join(
            pv.head[:25]) + "\n```"
        with panel.lock:
            panel.scene.show_saved(chosen.id, panel.actions.path(chosen.id))
            if len(pv.p_work):
                panel.scene.show_torch_frames(pv.p_work, pv.q_wxyz)
            else:
                panel.scene.hide_torch_frames()
        panel.host.paths_changed()

    def on_download(self, event: viser.GuiEvent) -> None:
        chosen = self.panel.selected_path()
        result = self.panel.actions.export(chosen.id, self.format_keys[self.format.value],
                                           self.options())
        assert event.client is not None  # (the guard runs callbacks of clients only)
        event.client.send_file_download(result.filename, result.content,
                                        save_immediately=True)
        body = result.filename + ("".join(f"\n{n}" for n in result.notes))
        self.panel.notify(event.client, "Program exported", body)
