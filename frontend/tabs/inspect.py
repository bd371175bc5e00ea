"""*Inspect*: is the seam weldable as fitted up? The Paths tab's saved path judged by a
joint specification (a stored one, a preset, or custom limits): the verdict, the path
coloured by it in the scene (layer "Inspection verdict"), the stretches out of window
(choosing one moves the view there), gap and step along the seam with the limits, the
report files; a specification stored (or a new version of it) and chosen for the part."""

from __future__ import annotations

from typing import Any

import numpy as np
import viser

from frontend.fields import set_value
from frontend.tabhost import TabHost
from frontend.tabs import NONE

#: the presets (request options), then the custom limits, then the stored specifications
PRESETS: dict[str, dict[str, Any]] = {
    "ISO 5817 B (misalignment)": {"preset": "iso5817", "level": "B"},
    "ISO 5817 C (misalignment)": {"preset": "iso5817", "level": "C"},
    "ISO 5817 D (misalignment)": {"preset": "iso5817", "level": "D"},
    "Laser butt-weld window": {"preset": "laser"},
}
CUSTOM = "Custom limits"
#: the stretch list's first entry: choosing a stretch below it moves the view there
GO_TO = "(choose one to go there)"
_SCALES: dict[str, Any] = {"x": {"time": False, "auto": True}, "y": {"auto": True}}


def _nan(values: list[float | None]) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], float)


def verdict_markdown(rep: Any) -> str:
    """The verdict as the tab (and the end-of-teaching summary) shows it."""
    head = ("**GO**" if rep.go else "**NO-GO**") + f" against {rep.spec.name}: {rep.reason}"
    lines = [head, f"coverage {rep.coverage_pct:.1f} % · limits " + ", ".join(
        f"{q} {v:.3f} mm" for q, v in rep.limits_mm.items())]
    for q, s in rep.stats.items():
        if s is not None:
            lines.append(f"{q} min {s.min_mm:.3f} · median {s.median_mm:.3f} · p95 "
                         f"{s.p95_mm:.3f} · max {s.max_mm:.3f} mm")
    if rep.straightness:
        lines.append(f"against the reference: max {rep.straightness['max_mm']:.3f} mm, RMS "
                     f"{rep.straightness['rms_mm']:.3f} mm")
    return "  \n".join(lines)


def stretch_label(k: int, w: Any) -> str:
    return (f"{k + 1}. {w.quantity} {w.from_mm:.1f}–{w.to_mm:.1f} mm (worst "
            f"{w.worst_mm:.3f} > {w.limit_mm:.3f})")


class InspectTab:
    def __init__(self, panel: TabHost) -> None:
        self.panel = panel
        gui, guard = panel.gui, panel.guard
        self.stored: dict[str, Any] = {}
        self.spec = gui.add_dropdown("Specification", (*PRESETS, CUSTOM))
        self.thickness = gui.add_number("Sheet t (mm)", 1.0, min=0.1, max=200.0, step=0.1)
        self.spot = gui.add_number("Laser spot (mm)", 0.6, min=0.05, max=20.0, step=0.05)
        with gui.add_folder("Custom limits (0: none)", expand_by_default=False):
            self.gap_max = gui.add_number("Gap ≤ (mm)", 0.05, min=0.0, max=100.0, step=0.005)
            self.step_max = gui.add_number("Step ≤ (mm)", 0.1, min=0.0, max=100.0, step=0.005)
            self.offset_max = gui.add_number("Offset ≤ (mm)", 0.0, min=0.0, max=100.0,
                                             step=0.01)
        self.reference = gui.add_dropdown("Reference path", (NONE,),
                                          hint="the offset from it and the straightness")
        self.inspect = gui.add_button("Inspect the saved path", icon=viser.Icon.RULER_MEASURE,
                                      disabled=True)
        self.inspect.on_click(guard(self.on_inspect))
        self.verdict = gui.add_markdown("")
        self.stretches = gui.add_dropdown("Out of window", (NONE,), disabled=True)
        self.stretches.on_update(guard(self.on_stretch))
        self.plot = gui.add_uplot(
            (np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1)),
            ({"label": "along the seam (mm)"},
             {"label": "gap (mm)", "stroke": "#2f5fa8", "width": 2},
             {"label": "gap limit", "stroke": "#2f5fa8", "dash": (6.0, 4.0), "width": 1},
             {"label": "step (mm)", "stroke": "#c8641e", "width": 2},
             {"label": "step limit", "stroke": "#c8641e", "dash": (6.0, 4.0), "width": 1}),
            title="Gap and step along the seam", scales=_SCALES, aspect=2.0, visible=False)
        with gui.add_folder("Across parts (SPC)", expand_by_default=False):
            self.spc_button = gui.add_button("Chart the seam's parts", icon=viser.Icon.CHART_DOTS,
                                             disabled=True,
                                             hint="the saved paths sharing its seam name")
            self.spc_button.on_click(guard(self.on_spc))
            self.spc_text = gui.add_markdown("")
            self.spc_plot = gui.add_uplot(
                (np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1), np.zeros(1)),
                ({"label": "part"}, {"label": "median gap (mm)", "stroke": "#2f5fa8",
                                     "width": 2},
                 {"label": "UCL", "stroke": "#888888", "dash": (4.0, 4.0), "width": 1},
                 {"label": "LCL", "stroke": "#888888", "dash": (4.0, 4.0), "width": 1},
                 {"label": "limit", "stroke": "#d62f2f", "dash": (6.0, 4.0), "width": 1}),
                title="I chart of the gap across parts", scales=_SCALES, aspect=2.0,
                visible=False)
        with gui.add_folder("Report", expand_by_default=False):
            self.operator = gui.add_text("Operator text", "")
            self.pdf = gui.add_button("PDF report", icon=viser.Icon.FILE_DOWNLOAD,
                                      disabled=True)
            self.pdf.on_click(guard(lambda e: self.on_report(e, "pdf")))
            self.html = gui.add_button("HTML report", icon=viser.Icon.FILE_DOWNLOAD,
                                       disabled=True)
            self.html.on_click(guard(lambda e: self.on_report(e, "html")))
            self.csv = gui.add_button("CSV per point", icon=viser.Icon.TABLE,
                                      disabled=True)
            self.csv.on_click(guard(lambda e: self.on_report(e, "csv")))
        with gui.add_folder("Store the specification", expand_by_default=False):
            self.spec_name = gui.add_text("Name", "")
            self.store = gui.add_button("Store (new version if the name exists)",
                                        icon=viser.Icon.DEVICE_FLOPPY)
            self.store.on_click(guard(self.on_store))
            self.choose = gui.add_button("Judge the saved path by it by default",
                                         icon=viser.Icon.PIN, disabled=True)
            self.choose.on_click(guard(self.on_choose))
        self.report: Any = None
        self._report_request: dict[str, Any] | None = None
        self._session: tuple[Any, str] = (None, "")

    # -- what the fields say -------------------------------------------------------------
    def show_specs(self) -> None:
        """The stored specifications in the dropdown (keeping the choice)."""
        self.stored = {f"#{v.id} {v.name} (v{v.version})": v
                       for v in self.panel.actions.specs()}
        previous = self.spec.value
        self.spec.options = (*PRESETS, CUSTOM, *self.stored)
        if previous in self.spec.options:
            set_value(self.spec, previous)

    def enable(self, have_paths: bool) -> None:
        for button in (self.inspect, self.pdf, self.html, self.csv, self.choose,
                       self.spc_button):
            button.disabled = not have_paths
        paths = self.panel.saved_paths()
        previous = self.reference.value
        self.reference.options = (NONE, *paths)
        if previous in self.reference.options:
            set_value(self.reference, previous)

    def request(self) -> dict[str, Any]:
        """The inspection's query options from the fields."""
        choice = self.spec.value
        t = float(self.thickness.value)
        req: dict[str, Any]
        if choice in self.stored:
            req = {"spec": self.stored[choice].id}
        elif choice in PRESETS:
            req = {**PRESETS[choice], "thickness_mm": t}
            if req["preset"] == "laser":
                req["spot_diameter_mm"] = float(self.spot.value)
        else:
            req = {"thickness_mm": t, **{k: float(h.value) for k, h in (
                ("gap_max_mm", self.gap_max), ("step_max_mm", self.step_max),
                ("offset_max_mm", self.offset_max)) if float(h.value) > 0}}
            if len(req) == 1:
                raise ValueError("custom limits: give at least one limit above 0")
        ref = self.panel.saved_paths().get(self.reference.value)
        if ref is not None:
            req["reference"] = ref.id
        if self.operator.value.strip():
            req["operator"] = self.operator.value.strip()
        return req

    # -- actions -------------------------------------------------------------------------
    def on_inspect(self, _: viser.GuiEvent) -> None:
        chosen = self.panel.selected_path()
        req = self.request()
        rep = self.panel.actions.inspect(chosen.id, req)
        self._report_request = req
        self.show_report(rep, f"**#{chosen.id} {chosen.name}**  \n")

    def show_report(self, rep: Any, title: str = "") -> None:
        self.report = rep
        self.verdict.content = title + verdict_markdown(rep)
        labels = tuple(stretch_label(k, w) for k, w in enumerate(rep.stretches))
        self.stretches.options = (GO_TO if labels else NONE, *labels)
        set_value(self.stretches, self.stretches.options[0])
        self.stretches.disabled = not labels
        pts = rep.points
        s = np.asarray(pts.s_mm, float)
        gap, step = _nan(pts.gap_mm), _nan(pts.step_mm)

        def limit(q: str) -> np.ndarray:
            v = rep.limits_mm.get(q)
            return np.full(len(s), np.nan if v is None else v)
        self.plot.data = (s, gap, limit("gap"), step, limit("step"))
        self.plot.visible = bool(len(s))
        with self.panel.lock:
            self.panel.scene.show_verdict(np.asarray(pts.p_work, float), list(pts.state))

    def session_verdict(self, generation: int) -> str:
        """The finished session's verdict against the tab's specification (a line of the
        end-of-teaching summary), judged once per session and specification."""
        try:
            req = self.request()
        except ValueError as exc:
            return f"verdict: not judged ({exc})"
        req.pop("reference", None)
        key = (generation, sorted(req.items()))
        if self._session[0] != key:
            try:
                rep = self.panel.actions.inspect(None, req)
                text = ("verdict **GO**" if rep.go else "verdict **NO-GO**") + \
                    f" against {rep.spec.name}: {rep.reason}"
            except (ValueError, LookupError, RuntimeError) as exc:
                text = f"verdict: not judged ({exc})"
            self._session = (key, text)
        return self._session[1]

    def on_stretch(self, event: viser.GuiEvent) -> None:
        """The view goes to the chosen stretch (from above, its length and a margin)."""
        rep = self.report
        if rep is None or self.stretches.value in (NONE, GO_TO) or event.client is None:
            return
        k = int(self.stretches.value.split(".", 1)[0]) - 1
        w = rep.stretches[k]
        s = np.asarray(rep.points.s_mm, float)
        inside = (s >= w.from_mm - 1e-6) & (s <= w.to_mm + 1e-6)
        p = np.asarray(rep.points.p_work, float)[inside if inside.any() else slice(None)]
        with self.panel.lock:
            world = self.panel.scene.in_world(p)
        margin = 3.0  # mm around the stretch
        self.panel.host.view(event.client, "top", (world.min(axis=0) - margin,
                                                   world.max(axis=0) + margin))

    def on_spc(self, _: viser.GuiEvent) -> None:
        """The I-MR figures and Cpk of gap and step across the seam's parts; the gap's I
        chart plotted."""
        chosen = self.panel.selected_path()
        req = self.request()
        req.pop("reference", None)
        spc = self.panel.actions.spc(chosen.id, req)
        lines = [f"**seam {spc.seam}**: {len(spc.parts)} parts, "
                 f"{sum(p.verdict == 'go' for p in spc.parts)} go"
                 + (f" ({spc.parts_left_out} older ones not charted)"
                    if spc.parts_left_out else "")]
        for c in spc.charts:
            cpk = "—" if c.cpk is None else f"{c.cpk:.2f}"
            out = sum(c.out_of_control)
            lines.append(f"{c.quantity} ({c.statistic} per part): mean {c.mean_mm:.4f} mm, "
                         f"UCL {c.ucl_mm:.4f}, MR̄ {c.mr_mean_mm:.4f}, Cpk {cpk} "
                         f"({c.reason}){f', {out} out of control' if out else ''}")
        self.spc_text.content = "  \n".join(lines)
        gap = next((c for c in spc.charts if c.quantity == "gap"), None)
        if gap is not None:
            k = np.arange(1.0, len(gap.values_mm) + 1.0)
            usl = np.nan if gap.usl_mm is None else gap.usl_mm
            self.spc_plot.data = (k, np.asarray(gap.values_mm, float),
                                  np.full(len(k), gap.ucl_mm), np.full(len(k), gap.lcl_mm),
                                  np.full(len(k), usl))
        self.spc_plot.visible = gap is not None

    def on_report(self, event: viser.GuiEvent, fmt: str) -> None:
        chosen = self.panel.selected_path()
        f = self.panel.actions.report(chosen.id, self.request(), fmt)
        if event.client is not None:
            event.client.send_file_download(f.filename, f.content)
        self.panel.notify(event.client, "Report written", f.filename)

    def _spec_body(self) -> dict[str, Any]:
        """The specification the fields give, as ``POST /api/specs`` takes it."""
        name = self.spec_name.value.strip()
        if not name:
            raise ValueError("name: give the specification a name")
        choice = self.spec.value
        t = float(self.thickness.value)
        if choice in self.stored:
            spec = self.stored[choice].spec.model_dump()
            return {**spec, "name": name, "thickness_mm": t}
        req = self.request()
        limits: dict[str, Any] = {}
        for q in ("gap", "step", "offset"):
            v = req.get(f"{q}_max_mm")
            if v is not None:
                limits[q] = {"constant_mm": v}
        if choice in PRESETS:  # the preset's own limits, as the server computed them
            if self.report is None or self._report_request != req:
                raise ValueError("inspect with this preset first: its limits are stored")
            return {**self.report.spec.model_dump(), "name": name}
        return {"name": name, "thickness_mm": t, "process": "", "limits": limits,
                "source": "custom"}

    def on_store(self, event: viser.GuiEvent) -> None:
        body = self._spec_body()
        existing = any(v.name == body["name"] for v in self.stored.values())
        saved = self.panel.actions.save_spec(body, new=not existing)
        self.show_specs()
        set_value(self.spec, f"#{saved.id} {saved.name} (v{saved.version})")
        self.panel.notify(event.client, "Specification stored",
                          f"{saved.name}, version {saved.version}")

    def on_choose(self, event: viser.GuiEvent) -> None:
        chosen = self.panel.selected_path()
        spec = self.stored.get(self.spec.value)
        if spec is None:
            raise ValueError("specification: choose a stored one (store it first)")
        self.panel.actions.choose_spec(chosen.id, spec.id)
        self.panel.notify(event.client, "Specification chosen",
                          f"#{chosen.id} {chosen.name} is judged by {spec.name} "
                          f"v{spec.version}")
