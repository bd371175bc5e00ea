"""*Calibrate*: the guided capture of each calibration step — the intrinsics, the laser
planes (board + laser at each pose), the hand-eye of the paper's stage rig (board views
at stage positions, then the tool-point view) or of a sensor on a robot (board views,
the flange poses from the robot's pose file) — on the simulated sensor (the twin
presents the board with each **Take view**) or on the selected camera (its newest
frames). The view with its detected corners (the laser stripes red), the views taken
(found or why not), where in the image corners have been seen (a 5×5 map, the empty
regions named), the board's tilts, what the step still needs; **Solve**: the step's
result with the residuals per view and the views rejected and why — for the intrinsics
their 1σ and the projection's 1σ as a map over the image (the seam's region outlined
against what the measurement needs) —, the warnings and the change against the
calibration in use; **Activate** makes it the one in use (refused while a session
runs)."""

from __future__ import annotations

import json
from typing import Any

import cv2
import numpy as np
import viser

from frontend.fields import set_value
from frontend.tabhost import TabHost
from frontend.tabs import NONE

#: the coverage map's colours: a region with corners, an empty one (BGR for OpenCV)
SEEN, EMPTY = (70, 170, 40), (60, 60, 200)
#: the steps as the tab names them → the capture's step
STEPS = {"Intrinsics": "intrinsics", "Laser planes": "laser",
         "Hand-eye (stage rig)": "stage", "Hand-eye (robot)": "robot"}
SOURCES = {"Simulated sensor": "simulated", "Selected camera": "camera"}
METHODS = ("park", "tsai", "horaud", "andreff", "daniilidis")
#: the largest pose file taken (bytes)
MAX_POSE_FILE = 2_000_000


def coverage_image(seen: list[list[bool]], width: int = 250) -> np.ndarray:
    """The 5×5 coverage as an RGB picture (green seen, red empty), ``width`` px wide."""
    grid = np.array(seen, bool)
    rows, cols = grid.shape
    cell = width // cols
    img = np.zeros((rows * cell, cols * cell, 3), np.uint8)
    for r in range(rows):
        for c in range(cols):
            img[r * cell:(r + 1) * cell - 2, c * cell:(c + 1) * cell - 2] = \
                SEEN[::-1] if grid[r, c] else EMPTY[::-1]
    return img


def view_image(image: np.ndarray, corners: Any, laser: np.ndarray | None = None,
               width: int = 640) -> np.ndarray:
    """The grey view as RGB with its detected corners drawn (green) and, for a laser
    pose, the laser frame's light in red, ``width`` px wide."""
    rgb = cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
    if laser is not None:
        rgb[..., 0] = np.maximum(rgb[..., 0], laser)
    scale = width / image.shape[1]
    rgb = cv2.resize(rgb, (width, int(round(image.shape[0] * scale))),
                     interpolation=cv2.INTER_AREA)
    if corners is not None:
        for u, v in np.asarray(corners, float).reshape(-1, 2) * scale:
            cv2.circle(rgb, (int(round(u)), int(round(v))), 3, (40, 200, 60), 1,
                       lineType=cv2.LINE_AA)
    return rgb


def uncertainty_image(projection_map: dict[str, Any], needed_px: float | None,
                      size: tuple[int, int], width: int = 320) -> tuple[np.ndarray, float]:
    """The projection's 1σ over the image as a colour map (RGB, ``width`` px wide, the
    image's aspect): 0 blue → the scale's top red, the top twice what the measurement
    needs (or the largest value when that is more); the seam's region outlined white,
    cells over the need crossed black. Returns the picture and its top (px)."""
    sigma = np.asarray(projection_map["sigma"], float)
    top = max(2.0 * (needed_px or 0.0), float(sigma.max()), 1e-9)
    w, h = size
    height = int(round(width * h / w))
    scaled = np.clip(sigma / top * 255.0, 0, 255).astype(np.uint8)
    big = cv2.resize(scaled, (width, height), interpolation=cv2.INTER_NEAREST)
    rgb = cv2.applyColorMap(big, cv2.COLORMAP_TURBO)[..., ::-1].copy()
    rows, cols = sigma.shape
    if needed_px is not None:
        for i in range(rows):
            for j in range(cols):
                if sigma[i, j] > needed_px:
                    x0, y0 = j * width // cols, i * height // rows
                    x1, y1 = (j + 1) * width // cols - 1, (i + 1) * height // rows - 1
                    cv2.line(rgb, (x0 + 2, y0 + 2), (x1 - 2, y1 - 2), (0, 0, 0), 1)
    u0, u1, v0, v1 = projection_map["seam_region"]
    cv2.rectangle(rgb, (int(u0 * width), int(v0 * height)),
                  (int(u1 * width) - 1, int(v1 * height) - 1), (255, 255, 255), 2)
    return rgb, top


def residuals_markdown(r: dict[str, Any]) -> str:
    """The solve's residuals per view as a table, then the rejected views and why."""
    rows = []
    for v in r.get("views", []):
        if "rms_px" in v:
            rows.append((v["name"], f"{v['rms_px']:.3f} px"))
        elif "rms_mm" in v:
            rows.append((v["name"], " / ".join(f"{x * 1000:.1f} µm" for x in v["rms_mm"])))
        elif "residual_deg" in v:
            rows.append((v["name"], f"{v['residual_mm'] * 1000:.1f} µm · "
                                    f"{v['residual_deg']:.4f}°"))
        else:
            rows.append((v["name"], f"{v['residual_mm'] * 1000:.1f} µm"))
    out = ["| view | residual |", "|---|---|"] + [f"| {n} | {x} |" for n, x in rows]
    out += [f"\n**rejected** {name}: {why}  " for name, why in r.get("rejected", {}).items()]
    return "\n".join(out)


class CalibrateTab:
    def __init__(self, panel: TabHost) -> None:
        self.panel = panel
        gui, guard = panel.gui, panel.guard
        self.step = gui.add_dropdown("Step", tuple(STEPS), initial_value="Intrinsics")
        self.step.on_update(guard(self.on_step))
        self.source = gui.add_dropdown("Source", tuple(SOURCES),
                                       initial_value="Simulated sensor")
        self.board = gui.add_text("Board (inner corners)", "9x6")
        self.square = gui.add_number("Square (mm)", 1.0, min=0.1, max=500.0, step=0.1)
        self.open = gui.add_button("New capture", icon=viser.Icon.CAMERA)
        self.open.on_click(guard(self.on_open))
        # the stage step from a camera: where the stage is (the twin knows it itself)
        self.stage = gui.add_vector2("Stage position (mm)", (0.0, 0.0), step=0.01,
                                     visible=False)
        self.tool = gui.add_checkbox("Tool-point view", False, visible=False, hint=(
            "the torch tip touched the board point below at the touch position, then the "
            "stage brought it under the camera"))
        self.point = gui.add_vector2("Touched board point (mm)", (4.0, 3.0), step=0.01,
                                     visible=False)
        self.touch = gui.add_vector2("Stage at the touch (mm)", (0.0, 0.0), step=0.01,
                                     visible=False)
        self.take = gui.add_button("Take view", icon=viser.Icon.CAPTURE, disabled=True)
        self.take.on_click(guard(self.on_take))
        self.poses = gui.add_upload_button("Robot pose file (JSON)", icon=viser.Icon.UPLOAD,
                                           mime_type="application/json", disabled=True,
                                           visible=False)
        self.poses.on_upload(guard(self.on_poses))
        self.view = gui.add_image(np.zeros((60, 80, 3), np.uint8), label="Last view "
                                  "(detected corners green, laser red)", format="jpeg")
        self.coverage = gui.add_image(coverage_image([[False] * 5] * 5), label="Coverage "
                                      "(green: corners seen)", format="png")
        self.status = gui.add_markdown("")
        self.method = gui.add_dropdown("Hand-eye method", METHODS, visible=False)
        self.solve = gui.add_button("Solve", icon=viser.Icon.CALCULATOR, disabled=True)
        self.solve.on_click(guard(self.on_solve))
        self.result = gui.add_markdown("")
        self.uncertainty = gui.add_image(np.zeros((30, 40, 3), np.uint8), label=(
            "Projection 1σ over the image (seam region outlined, crossed: over the need)"),
            format="png", visible=False)
        self.residuals = gui.add_markdown("")
        self.activate = gui.add_button("Activate this calibration", color="red",
                                       icon=viser.Icon.CHECK, disabled=True)
        self.activate.on_click(guard(self.on_activate))
        # the history: every version, its change against the one in use, rollback
        self.refresh = gui.add_button("Show the calibration history", icon=viser.Icon.HISTORY)
        self.refresh.on_click(guard(self.on_refresh))
        self.history = gui.add_dropdown("Calibration versions", (NONE,))
        self.history.on_update(guard(self.on_history))
        self.history_info = gui.add_markdown("")
        self.rollback = gui.add_button("Activate the chosen version", icon=viser.Icon.RESTORE,
                                       disabled=True)
        self.rollback.on_click(guard(self.on_rollback))
        self._versions: dict[str, int] = {}
        self.capture_id: int | None = None
        self.capture_step = "intrinsics"
        self.capture_source = "simulated"
        self.version: int | None = None

    def on_step(self, _: viser.GuiEvent) -> None:
        step = STEPS[self.step.value]
        self.method.visible = self.poses.visible = step == "robot"

    def _show_stage_fields(self) -> None:
        on = self.capture_step == "stage" and self.capture_source != "simulated"
        for widget in (self.stage, self.tool, self.point, self.touch):
            widget.visible = on

    def on_open(self, _: viser.GuiEvent) -> None:
        step, source = STEPS[self.step.value], SOURCES[self.source.value]
        st = self.panel.actions.capture_open(self.board.value, float(self.square.value),
                                             step, source)
        self.capture_id, self.version = st["id"], None
        self.capture_step, self.capture_source = step, source
        self.take.disabled = False
        self.poses.disabled = step != "robot"
        self.solve.disabled = self.activate.disabled = True
        self.result.content = self.residuals.content = ""
        self.uncertainty.visible = False
        self._show_stage_fields()
        self.show_status(st)

    def on_take(self, _: viser.GuiEvent) -> None:
        if self.capture_id is None:
            raise ValueError("capture: open one first")
        given: dict[str, Any] = {}
        if self.capture_step == "stage" and self.capture_source != "simulated":
            given["stage"] = list(self.stage.value)
            if self.tool.value:
                given["tool_point"] = {"board_point_mm": list(self.point.value),
                                       "touch_stage": list(self.touch.value)}
        st, image, corners, laser = self.panel.actions.capture_view(self.capture_id, given)
        self.view.image = view_image(image, corners, laser)
        set_value(self.tool, False)
        self.show_status(st)

    def on_poses(self, event: viser.GuiEvent) -> None:
        if self.capture_id is None:
            raise ValueError("capture: open one first")
        upload = (event.target or self.poses).value  # the file the event brought
        if len(upload.content) > MAX_POSE_FILE:
            raise ValueError(f"pose file: larger than {MAX_POSE_FILE // 1000} kB")
        try:
            doc = json.loads(upload.content.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"pose file: not JSON ({exc})") from None
        st = self.panel.actions.capture_poses(self.capture_id, doc)
        self.show_status(st)
        self.panel.notify(event.client, "Flange poses taken",
                          f"{len(st['views'])} views from {upload.name}")

    def show_status(self, st: dict[str, Any]) -> None:
        views = st["views"]
        found = sum(v["found"] for v in views)
        lines = [f"**{found} of {len(views)} views** with the board"]
        for v in views[-5:]:
            text = f"{v['corners']} corners" if v["found"] else f"not found ({v['reason']})"
            if "stripes" in v:
                text += f", {v['stripes']} laser lines"
            if "stage" in v:
                text += f", stage {v['stage'][0]:.2f}, {v['stage'][1]:.2f} mm"
            lines.append(f"{v['name']}: {text}")
        cov = st["coverage"]
        lines.append(cov["hint"] or "the whole image is covered")
        if st["tilts_deg"]:
            lines.append(f"board tilts {min(st['tilts_deg']):.0f}–{max(st['tilts_deg']):.0f}°")
        lines += [f"still needed: {n}" for n in st["needs"]]
        self.status.content = "  \n".join(lines)
        self.coverage.image = coverage_image(cov["seen"])
        self.solve.disabled = bool(st["needs"])

    def on_solve(self, event: viser.GuiEvent) -> None:
        if self.capture_id is None:
            raise ValueError("capture: open one first")
        r = self.panel.actions.capture_solve(self.capture_id, self.method.value)
        self.version = r["version"]
        lines = [f"**version {r['version']}** (not active yet)"]
        lines += getattr(self, f"_{r['step']}_lines")(r)
        lines += [f"⚠ {w}" for w in r["warnings"]] + [f"note: {n}" for n in r["notes"]]
        if r["change"]:
            lines.append(change_text(r["change"]))
        self.result.content = "  \n".join(lines)
        self.residuals.content = residuals_markdown(r)
        self.activate.disabled = False
        self.on_refresh(event)
        self.panel.notify(event.client, "Calibration solved",
                          f"version {r['version']}: activate it to use it")

    def _intrinsics_lines(self, r: dict[str, Any]) -> list[str]:
        i, s, p = r["intrinsics"], r["std"], r["projection_px"]
        pm = r["projection_map"]
        image, top = uncertainty_image(pm, p["needed"], tuple(pm["image_size"]))
        self.uncertainty.image, self.uncertainty.visible = image, True
        need = "" if p["needed"] is None else f" (needed ≤ {p['needed']:.3f} px)"
        return [f"RMS {r['rms_px']:.3f} px over {len(r['views'])} views",
                f"fx {i['fx']:.2f} ±{s['fx']:.2f} · fy {i['fy']:.2f} ±{s['fy']:.2f} · "
                f"cx {i['cx']:.2f} ±{s['cx']:.2f} · cy {i['cy']:.2f} ±{s['cy']:.2f} px (1σ)",
                f"projection 1σ: centre {p['centre']:.3f} px · where the seam is imaged "
                f"≤ {p['seam']:.3f} px{need} · worst {p['worst']:.3f} px",
                f"map: blue 0 → red {top:.3f} px"]

    def _laser_lines(self, r: dict[str, Any]) -> list[str]:
        out = []
        for k, p in enumerate(r["planes"]):
            u = p["uncertainty"]
            out.append(f"plane {k}: d {p['d_mm']:.4f} mm · RMS {p['rms_mm'] * 1000:.1f} µm "
                       f"over {p['poses']} poses" + ("" if u is None else
                       f" · 1σ {u['normal_deg']:.4f}° / point {u['point_mm'] * 1000:.2f} µm "
                       f"at {u['distance_mm']:.0f} mm"))
        return out

    def _stage_lines(self, r: dict[str, Any]) -> list[str]:
        t = np.asarray(r["T_world_camera"])[:3, 3]
        return [f"T_world_camera translation {t[0]:.4f}, {t[1]:.4f}, {t[2]:.4f} mm · "
                f"stage vs board {r['displacement_rms_mm'] * 1000:.1f} µm RMS · board "
                f"turned ≤ {r['board_rotation_deg']:.3f}° · tool point from "
                f"{r['tool_point_view']}"]

    def _robot_lines(self, r: dict[str, Any]) -> list[str]:
        t = np.asarray(r["T_flange_camera"])[:3, 3]
        return [f"T_flange_camera translation {t[0]:.3f}, {t[1]:.3f}, {t[2]:.3f} mm "
                f"({r['method']}) · board scatter {r['board_scatter_rms_mm'] * 1000:.1f} µm "
                "RMS"]

    def on_activate(self, event: viser.GuiEvent) -> None:
        if self.version is None:
            raise ValueError("calibration: solve first")
        self.panel.actions.activate_calibration(self.version)
        self.activate.disabled = True
        self.on_refresh(event)
        self.panel.notify(event.client, "Calibration activated",
                          f"version {self.version} is in use")

    def on_refresh(self, _: viser.GuiEvent) -> None:
        versions = self.panel.actions.calibration_versions()
        self._versions = {version_label(v): v["version"] for v in versions}
        self.history.options = (NONE, *self._versions)
        set_value(self.history, NONE)
        self.history_info.content = f"{len(versions)} stored version(s)"
        self.rollback.disabled = True

    def on_history(self, _: viser.GuiEvent) -> None:
        version = self._versions.get(self.history.value)
        self.rollback.disabled = version is None
        if version is None:
            self.history_info.content = ""
            return
        v = self.panel.actions.calibration_version(version)
        self.history_info.content = version_markdown(v)
        self.rollback.disabled = bool(v["active"])

    def on_rollback(self, event: viser.GuiEvent) -> None:
        version = self._versions.get(self.history.value)
        if version is None:
            raise ValueError("calibration versions: choose one")
        self.panel.actions.activate_calibration(version)
        self.on_refresh(event)
        self.panel.notify(event.client, "Calibration activated",
                          f"version {version} is in use")


def change_text(ch: dict[str, Any]) -> str:
    """A calibration's change against the one in use, in words."""
    against = (f"version {ch['against_version']}" if ch["against_version"]
               else "the simulator's calibration")
    return (f"against {against} in use: focal length {ch['focal_pct']:+.3f} % · principal "
            f"point {ch['principal_px']:.2f} px · planes {ch['plane_deg']:.3f}° / "
            f"{ch['plane_mm']:.4f} mm · hand-eye {ch['hand_eye_deg']:.3f}° / "
            f"{ch['hand_eye_mm']:.4f} mm")


def version_label(v: dict[str, Any]) -> str:
    """A version as the history's list names it."""
    note = v["note"] if len(v["note"]) <= 48 else v["note"][:47] + "…"
    return (f"v{v['version']} · {str(v['created'])[:16].replace('T', ' ')} · "
            f"{v['author'] or 'no author'} · {note or 'no note'}"
            + (" (in use)" if v["active"] else ""))


def version_markdown(v: dict[str, Any]) -> str:
    """A chosen version: who and why, its figures, its change against the one in use."""
    q = v["quality"]
    lines = [f"**version {v['version']}**" + (" — in use" if v["active"] else "")
             + f", stored {str(v['created'])[:19].replace('T', ' ')} by "
             f"{v['author'] or 'no author'}: {v['note'] or 'no note'}"]
    if "reprojection_rms_px" in q:
        lines.append(f"intrinsics: RMS {q['reprojection_rms_px']:.3f} px over "
                     f"{q.get('intrinsics_views', '?')} views")
    if "laser_plane_rms_mm" in q:
        lines.append("laser planes: RMS " + " / ".join(
            f"{x * 1000:.1f} µm" for x in q["laser_plane_rms_mm"]))
    if "hand_eye" in q:
        lines.append(f"hand-eye: {q['hand_eye']}")
    if v.get("change") and not v["active"]:
        lines.append(change_text(v["change"]))
    return "  \n".join(lines)
