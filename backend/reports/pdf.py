"""The inspection report as PDF for the audit: reportlab pages, matplotlib figures (the
Agg canvas, no display, no pyplot state: safe in server threads), DejaVu Sans from
matplotlib's own data for every character an operator types. User text is escaped
before reportlab's paragraph markup sees it."""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from functools import lru_cache
from xml.sax.saxutils import escape

import matplotlib
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from reportlab.lib import colors
from reportlab.lib.pagesizes import A4
from reportlab.lib.styles import ParagraphStyle, getSampleStyleSheet
from reportlab.lib.units import mm
from reportlab.pdfbase import pdfmetrics
from reportlab.pdfbase.ttfonts import TTFont
from reportlab.platypus import (
    Image,
    KeepTogether,
    Paragraph,
    SimpleDocTemplate,
    Spacer,
    Table,
    TableStyle,
)

from backend.reports._series import (
    LABELS,
    STATE_COLOURS,
    envelope,
    listed_stretches,
    profiles,
    spans,
    thinned,
    top_view,
)
from backend.schemas.inspection import InspectionReport

FONT = "DejaVuSans"


@lru_cache(maxsize=1)
def _fonts() -> str:
    ttf = os.path.join(matplotlib.get_data_path(), "fonts", "ttf")
    pdfmetrics.registerFont(TTFont(FONT, os.path.join(ttf, "DejaVuSans.ttf")))
    pdfmetrics.registerFont(TTFont(FONT + "-Bold", os.path.join(ttf, "DejaVuSans-Bold.ttf")))
    return FONT


def _png(fig: Figure) -> io.BytesIO:
    buf = io.BytesIO()
    FigureCanvasAgg(fig).print_png(buf)
    buf.seek(0)
    return buf


def profile_figure(report: InspectionReport) -> Figure:
    """Gap and step (and offset) along the seam, the limits drawn, failing stretches
    shaded."""
    prof = profiles(report)
    fig = Figure(figsize=(7.2, 1.9 * max(len(prof), 1)), dpi=150, layout="constrained")
    axes = fig.subplots(max(len(prof), 1), 1, sharex=True, squeeze=False)[:, 0]
    for ax, pr in zip(axes, prof, strict=False):
        ax.plot(*envelope(pr.s_mm, pr.value_mm), lw=1.0, color="#2f5fa8", label="measured")
        if pr.limit_mm is not None:
            ax.axhline(pr.limit_mm, color=STATE_COLOURS["fail"], lw=1.0, ls="--",
                       label=f"limit {pr.limit_mm:.3f} mm")
        for a, b in spans(report, pr.quantity):
            ax.axvspan(a, b, color=STATE_COLOURS["fail"], alpha=0.15, lw=0)
        ax.set_ylabel(LABELS[pr.quantity], fontsize=7)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="upper right")
    axes[-1].set_xlabel("along the seam (mm)", fontsize=7)
    return fig


def top_figure(report: InspectionReport) -> Figure:
    fig = Figure(figsize=(7.2, 2.6), dpi=150, layout="constrained")
    ax = fig.subplots()
    for state, xy in top_view(report).items():
        if len(xy):
            dots = thinned(xy)
            ax.scatter(dots[:, 0], dots[:, 1], s=3, color=STATE_COLOURS[state], label=state)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (mm, workpiece)", fontsize=7)
    ax.set_ylabel("y (mm)", fontsize=7)
    ax.tick_params(labelsize=7)
    ax.set_title("The seam from above, by verdict", fontsize=8)
    ax.legend(fontsize=6, markerscale=3)
    return fig


#: the most characters of an operator's text a table cell holds (the rest follows the
#: tables in full: a table row cannot be taller than a page)
CELL_CHARS = 300


def _short(text: str) -> str:
    return text if len(text) <= CELL_CHARS else text[:CELL_CHARS] + " … (in full below)"


def _image(fig: Figure, width_mm: float = 180.0) -> Image:
    w, h = fig.get_size_inches()
    return Image(_png(fig), width=width_mm * mm, height=width_mm * mm * h / w)


def pdf_report(report: InspectionReport) -> bytes:
    font = _fonts()
    styles = getSampleStyleSheet()
    body = ParagraphStyle("body", parent=styles["BodyText"], fontName=font, fontSize=9,
                          leading=11.5)
    small = ParagraphStyle("small", parent=body, fontSize=7.5, leading=9.5)
    h1 = ParagraphStyle("h1", parent=styles["Heading1"], fontName=font + "-Bold", fontSize=15)
    h2 = ParagraphStyle("h2", parent=styles["Heading2"], fontName=font + "-Bold", fontSize=11)
    verdict_colour = "#2e9e44" if report.go else "#d62f2f"

    def p(text: object, style: ParagraphStyle = body) -> Paragraph:
        return Paragraph(escape(str(text)), style)

    def table(rows: Sequence[Sequence[object]], widths: list[float]) -> Table:
        tb = Table([[c if isinstance(c, Paragraph) else p(c, small) for c in r] for r in rows],
                   colWidths=[w * mm for w in widths], repeatRows=1)
        tb.setStyle(TableStyle([("GRID", (0, 0), (-1, -1), 0.3, colors.grey),
                                ("BACKGROUND", (0, 0), (-1, 0), colors.HexColor("#e8ecf2")),
                                ("VALIGN", (0, 0), (-1, -1), "TOP")]))
        return tb

    t = report.traceability
    story: list = [
        p(f"Joint inspection — {t.path_name or 'seam'}", h1),
        Paragraph(f'<font color="{verdict_colour}"><b>{report.verdict.upper()}</b></font> '
                  + escape(report.reason), ParagraphStyle("v", parent=body, fontSize=12,
                                                          leading=15)),
        Spacer(1, 3 * mm),
        table([["part", t.path_name], ["seam", t.seam],
               ["path id", "" if t.path_id is None else t.path_id],
               ["taught", "" if t.taught is None else t.taught.isoformat(timespec="seconds")],
               ["inspected", t.inspected.isoformat(timespec="seconds")],
               ["source", t.source], ["notes", _short(t.notes)],
               ["operator", _short(t.operator)],
               ["seamteach version", t.seamteach_version],
               ["calibration version", t.calibration_version],
               ["specification", f"{report.spec.name}"
                + ("" if t.spec_version is None else
                   f" (id {t.spec_id}, version {t.spec_version})")]], [40, 140]),
        Spacer(1, 3 * mm), p("Specification", h2),
        table([["quantity", "limit", "at t", "1σ of the measurement"]]
              + [[q, f"{lim.coefficient:g}·t + {lim.constant_mm:g} mm"
                  + ("" if lim.cap_mm is None else f", max {lim.cap_mm:g} mm"),
                  f"{report.limits_mm.get(q, float('nan')):.4f} mm",
                  f"{report.sigma_mm.get(q, float('nan')):.4f} mm"]
                 for q, lim in report.spec.limits.items()], [30, 70, 35, 45]),
        p(f"sheet thickness t = {report.spec.thickness_mm:g} mm; process: "
          f"{report.spec.process or '—'}; source: {report.spec.source}. A point passes "
          f"only where the probability that the true value exceeds the limit is at most "
          f"{100 * report.risk:g} %; below confidence {report.min_confidence:g} (bridged "
          "or unsure) it is not measured, never passed.", small),
        p(report.disclaimer, small),
        Spacer(1, 2 * mm), p("Result", h2),
        p(f"coverage {report.coverage_pct:.1f} % of the points measured"
          + ("" if not report.unjudged else
             f"; not judged (no data): {', '.join(report.unjudged)}")),
        table([["quantity", "min", "median", "p95", "max"]]
              + [[q, f"{s.min_mm:.4f}", f"{s.median_mm:.4f}", f"{s.p95_mm:.4f}",
                  f"{s.max_mm:.4f}"] if s else [q, "—", "—", "—", "—"]
                 for q, s in report.stats.items()], [36, 36, 36, 36, 36]),
    ]
    if report.straightness:
        s = report.straightness
        story.append(p(f"against the reference: max {s['max_mm']:.4f} mm, RMS "
                       f"{s['rms_mm']:.4f} mm, rotation {s['rotation_deg']:.3f}°"))
    story += [Spacer(1, 2 * mm), p("Stretches out of window", h2)]
    listed, left_out = listed_stretches(report)
    if listed:
        story.append(table([["quantity", "from (mm)", "to (mm)", "worst (mm)", "limit (mm)"]]
                           + [[w.quantity, f"{w.from_mm:.2f}", f"{w.to_mm:.2f}",
                               f"{w.worst_mm:.4f}", f"{w.limit_mm:.4f}"]
                              for w in listed], [36, 36, 36, 36, 36]))
        if left_out:
            story.append(p(f"{len(report.stretches)} stretches out of window: the "
                           f"{len(listed)} worst are listed, {left_out} more are in the CSV "
                           "and JSON reports (every point and stretch).", small))
    else:
        story.append(p("none"))
    for label, text in (("Notes", t.notes), ("Operator", t.operator)):
        if text != _short(text):  # in full: a paragraph splits across pages, a cell cannot
            story += [Spacer(1, 2 * mm), p(label, h2), p(text, small)]
    story += [Spacer(1, 3 * mm), KeepTogether([p("Along the seam", h2),
                                               _image(profile_figure(report))]),
              Spacer(1, 2 * mm), _image(top_figure(report))]
    buf = io.BytesIO()
    doc = SimpleDocTemplate(buf, pagesize=A4, leftMargin=15 * mm, rightMargin=15 * mm,
                            topMargin=14 * mm, bottomMargin=14 * mm,
                            title=f"Joint inspection {t.path_name}", author="seamteach",
                            subject=report.verdict)

    def footer(canvas, _doc) -> None:
        canvas.setFont(font, 7)
        canvas.drawString(15 * mm, 8 * mm, f"seamteach {t.seamteach_version} · "
                          f"calibration {t.calibration_version} · page {canvas.getPageNumber()}")

    doc.build(story, onFirstPage=footer, onLaterPages=footer)
    return buf.getvalue()
