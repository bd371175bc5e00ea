"""*Calibrate*: the guided capture of the intrinsics on the simulated sensor — the twin
presents the board at the next guided pose with each **Take view**; the view with its
detected corners, the views taken (found or why not), where in the image corners have
been seen (a 5×5 map, the empty regions named) and the board's tilts; **Solve**: the
intrinsics with their uncertainty (1σ of each, the projection's 1σ at the centre, where
the seam is imaged and at worst), the rejected views and why, the warnings, and the
change against the calibration in use; **Activate** makes it the one in use (refused
while a session runs)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
import viser

if TYPE_CHECKING:
    from frontend.panel import Panel

#: the coverage map's colours: a region with corners, an empty one (BGR for OpenCV)
SEEN, EMPTY = (70, 170, 40), (60, 60, 200)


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


def view_image(image: np.ndarray, corners: Any, width: int = 640) -> np.ndarray:
    """The grey view as RGB with its detected corners drawn (green), ``width`` px wide."""
    rgb = cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
    scale = width / image.shape[1]
    rgb = cv2.resize(rgb, (width, int(round(image.shape[0] * scale))),
                     interpolation=cv2.INTER_AREA)
    if corners is not None:
        for u, v in np.asarray(corners, float).reshape(-1, 2) * scale:
            cv2.circle(rgb, (int(round(u)), int(round(v))), 3, (40, 200, 60), 1,
                       lineType=cv2.LINE_AA)
    return rgb


class CalibrateTab:
    def __init__(self, panel: Panel) -> None:
        self.panel = panel
        gui, guard = panel.gui, panel.guard
        self.board = gui.add_text("Board (inner corners)", "9x6")
        self.square = gui.add_number("Square (mm)", 1.0, min=0.1, max=500.0, step=0.1)
        self.open = gui.add_button("New capture (simulated sensor)", icon=viser.Icon.CAMERA)
        self.open.on_click(guard(self.on_open))
        self.take = gui.add_button("Take view", icon=viser.Icon.CAPTURE, disabled=True)
        self.take.on_click(guard(self.on_take))
        self.view = gui.add_image(np.zeros((60, 80, 3), np.uint8), label="Last view "
                                  "(detected corners green)", format="jpeg")
        self.coverage = gui.add_image(coverage_image([[False] * 5] * 5), label="Coverage "
                                      "(green: corners seen)", format="png")
        self.status = gui.add_markdown("")
        self.solve = gui.add_button("Solve the intrinsics", icon=viser.Icon.CALCULATOR,
                                    disabled=True)
        self.solve.on_click(guard(self.on_solve))
        self.result = gui.add_markdown("")
        self.activate = gui.add_button("Activate this calibration", color="red",
                                       icon=viser.Icon.CHECK, disabled=True)
        self.activate.on_click(guard(self.on_activate))
        self.capture_id: int | None = None
        self.version: int | None = None

    def on_open(self, _: viser.GuiEvent) -> None:
        st = self.panel.actions.capture_open(self.board.value, float(self.square.value))
        self.capture_id, self.version = st["id"], None
        self.take.disabled = False
        self.solve.disabled = self.activate.disabled = True
        self.result.content = ""
        self.show_status(st)

    def on_take(self, _: viser.GuiEvent) -> None:
        if self.capture_id is None:
            raise ValueError("capture: open one first")
        st, image, corners = self.panel.actions.capture_view(self.capture_id)
        self.view.image = view_image(image, corners)
        self.show_status(st)
        self.solve.disabled = sum(v["found"] for v in st["views"]) < 3

    def show_status(self, st: dict[str, Any]) -> None:
        views = st["views"]
        found = sum(v["found"] for v in views)
        lines = [f"**{found} of {len(views)} views** with the board"]
        for v in views[-5:]:
            lines.append(f"{v['name']}: " + (f"{v['corners']} corners" if v["found"] else
                                             f"not found ({v['reason']})"))
        cov = st["coverage"]
        lines.append(cov["hint"] or "the whole image is covered")
        if st["tilts_deg"]:
            lines.append(f"board tilts {min(st['tilts_deg']):.0f}–{max(st['tilts_deg']):.0f}°")
        self.status.content = "  \n".join(lines)
        self.coverage.image = coverage_image(cov["seen"])

    def on_solve(self, event: viser.GuiEvent) -> None:
        if self.capture_id is None:
            raise ValueError("capture: open one first")
        r = self.panel.actions.capture_solve(self.capture_id)
        self.version = r["version"]
        i, s, p = r["intrinsics"], r["std"], r["projection_px"]
        lines = [f"**version {r['version']}** (not active yet): RMS {r['rms_px']:.3f} px over "
                 f"{len(r['views'])} views",
                 f"fx {i['fx']:.2f} ±{s['fx']:.2f} · fy {i['fy']:.2f} ±{s['fy']:.2f} · "
                 f"cx {i['cx']:.2f} ±{s['cx']:.2f} · cy {i['cy']:.2f} ±{s['cy']:.2f} px (1σ)",
                 f"projection 1σ: centre {p['centre']:.3f} px · where the seam is imaged "
                 f"≤ {p['seam']:.3f} px · worst {p['worst']:.3f} px"]
        lines += [f"rejected {name}: {why}" for name, why in r["rejected"].items()]
        lines += [f"⚠ {w}" for w in r["warnings"]] + [f"note: {n}" for n in r["notes"]]
        ch = r["change"]
        if ch:
            lines.append(f"against version {ch['against_version']} in use: focal length "
                         f"{ch['focal_pct']:+.3f} % · principal point {ch['principal_px']:.2f} "
                         "px")
        self.result.content = "  \n".join(lines)
        self.activate.disabled = False
        self.panel.notify(event.client, "Calibration solved",
                          f"version {r['version']}: activate it to use it")

    def on_activate(self, event: viser.GuiEvent) -> None:
        if self.version is None:
            raise ValueError("calibration: solve first")
        self.panel.actions.activate_calibration(self.version)
        self.activate.disabled = True
        self.panel.notify(event.client, "Calibration activated",
                          f"version {self.version} is in use")
