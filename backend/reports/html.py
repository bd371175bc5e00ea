"""The inspection report as one offline HTML file for engineers: plotly's script inlined
(no CDN, no request), the figures as JSON data handed to ``Plotly.newPlot``, the text by
jinja2 with autoescaping. The figures' JSON is made safe inside ``<script>``."""

from __future__ import annotations

import json
from functools import lru_cache
from typing import Any

import jinja2
import numpy as np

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
from backend.schemas.inspection import InspectionReport, SpcReport


@lru_cache(maxsize=1)
def _plotly_js() -> str:
    from plotly.offline import get_plotlyjs
    return get_plotlyjs()


def _list(a: np.ndarray) -> list[float | None]:
    return [None if not np.isfinite(x) else round(float(x), 5) for x in a]


def _figures(report: InspectionReport) -> list[dict[str, Any]]:
    """Gap and step (and offset) along the seam with the limits, the seam from above."""
    figs: list[dict[str, Any]] = []
    for pr in profiles(report):
        line = envelope(pr.s_mm, pr.value_mm)
        data: list[dict[str, Any]] = [{"type": "scatter", "mode": "lines", "name": "measured",
                                       "x": _list(line[0]), "y": _list(line[1]),
                                       "line": {"color": "#2f5fa8", "width": 1.5}}]
        shapes = [{"type": "rect", "xref": "x", "yref": "paper", "x0": a,
                   "x1": b, "y0": 0, "y1": 1, "fillcolor": STATE_COLOURS["fail"],
                   "opacity": 0.15, "line": {"width": 0}}
                  for a, b in spans(report, pr.quantity)]
        if pr.limit_mm is not None:
            data.append({"type": "scatter", "mode": "lines", "name": f"limit {pr.limit_mm:.3f}",
                         "x": [float(pr.s_mm[0]), float(pr.s_mm[-1])],
                         "y": [pr.limit_mm, pr.limit_mm],
                         "line": {"color": STATE_COLOURS["fail"], "dash": "dash"}})
        figs.append({"id": f"profile-{pr.quantity}", "data": data, "layout": {
            "title": {"text": LABELS[pr.quantity] + " along the seam"}, "shapes": shapes,
            "xaxis": {"title": {"text": "along the seam (mm)"}},
            "yaxis": {"title": {"text": LABELS[pr.quantity]}}, "height": 300,
            "margin": {"t": 40, "b": 40}}})
    top = [{"type": "scatter", "mode": "markers",
            "name": state, "x": _list(xy[:, 0]), "y": _list(xy[:, 1]),
            "marker": {"color": STATE_COLOURS[state], "size": 4}}
           for state, xy in ((k, thinned(v)) for k, v in top_view(report).items()) if len(xy)]
    figs.append({"id": "top", "data": top, "layout": {
        "title": {"text": "The seam from above, by verdict"},
        "xaxis": {"title": {"text": "x (mm, workpiece)"}},
        "yaxis": {"title": {"text": "y (mm)"}, "scaleanchor": "x"}, "height": 380}})
    return figs


def _spc_figures(spc: SpcReport | None) -> list[dict[str, Any]]:
    """Per charted quantity its individuals chart and its moving-range chart."""
    figs: list[dict[str, Any]] = []
    for c in (spc.charts if spc else []):
        k = list(range(1, len(c.values_mm) + 1))
        lines = [("UCL", c.ucl_mm), ("mean", c.mean_mm), ("LCL", c.lcl_mm)]
        if c.usl_mm is not None:
            lines.append(("limit", c.usl_mm))
        data = [{"type": "scatter", "mode": "lines+markers", "name": f"part {c.statistic}",
                 "x": k, "y": c.values_mm}] + [
            {"type": "scatter", "mode": "lines", "name": n, "x": [1, len(k)], "y": [v, v],
             "line": {"dash": "dot"}} for n, v in lines]
        figs.append({"id": f"spc-{c.quantity}", "data": data, "layout": {
            "title": {"text": f"I chart: {c.quantity} {c.statistic} per part"
                      + ("" if c.cpk is None else f" — Cpk {c.cpk:.2f}")},
            "xaxis": {"title": {"text": "part"}, "dtick": 1}, "height": 300}})
        mr = [None, *c.moving_range_mm]
        figs.append({"id": f"spc-mr-{c.quantity}", "data": [
            {"type": "scatter", "mode": "lines+markers", "name": "moving range", "x": k,
             "y": mr},
            {"type": "scatter", "mode": "lines", "name": "UCL", "x": [1, len(k)],
             "y": [c.mr_ucl_mm, c.mr_ucl_mm], "line": {"dash": "dot"}},
            {"type": "scatter", "mode": "lines", "name": "mean", "x": [1, len(k)],
             "y": [c.mr_mean_mm, c.mr_mean_mm], "line": {"dash": "dot"}}], "layout": {
            "title": {"text": f"MR chart: {c.quantity} {c.statistic}"},
            "xaxis": {"title": {"text": "part"}, "dtick": 1}, "height": 260}})
    return figs


_TEMPLATE = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined).from_string(
    """<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="{{ csp | safe }}">
<title>Joint inspection — {{ t.path_name }}</title>
<style>body{font-family:sans-serif;max-width:1100px;margin:1em auto;color:#222}
table{border-collapse:collapse;margin:.5em 0}td,th{border:1px solid #bbb;padding:2px 8px;
text-align:left;font-size:90%}.go{color:#2e9e44}.nogo{color:#d62f2f}.small{font-size:85%;
color:#555}</style>
<script>{{ plotly_js | safe }}</script></head><body>
<h1>Joint inspection — {{ t.path_name }}</h1>
<p id="verdict" class="{{ 'go' if r.go else 'nogo' }}"><b>{{ r.verdict | upper }}</b>
{{ r.reason }}</p>
<table id="traceability">
<tr><th>part</th><td>{{ t.path_name }}</td></tr><tr><th>seam</th><td>{{ t.seam }}</td></tr>
<tr><th>path id</th><td>{{ t.path_id if t.path_id is not none else '' }}</td></tr>
<tr><th>taught</th><td>{{ t.taught.isoformat() if t.taught else '' }}</td></tr>
<tr><th>inspected</th><td>{{ t.inspected.isoformat() }}</td></tr>
<tr><th>source</th><td>{{ t.source }}</td></tr><tr><th>notes</th><td>{{ t.notes }}</td></tr>
<tr><th>operator</th><td>{{ t.operator }}</td></tr>
<tr><th>seamteach version</th><td>{{ t.seamteach_version }}</td></tr>
<tr><th>calibration version</th><td>{{ t.calibration_version }}</td></tr>
<tr><th>specification</th><td>{{ r.spec.name }}{% if t.spec_version is not none %}
 (id {{ t.spec_id }}, version {{ t.spec_version }}){% endif %}</td></tr></table>
<h2>Specification</h2>
<table><tr><th>quantity</th><th>limit</th><th>at t</th><th>1σ</th></tr>
{% for q, lim in r.spec.limits.items() %}<tr><td>{{ q }}</td><td>{{ '%g' % lim.coefficient }}·t
+ {{ '%g' % lim.constant_mm }} mm{% if lim.cap_mm is not none %}, max {{ '%g' % lim.cap_mm }}
mm{% endif %}</td><td>{{ '%.4f' % r.limits_mm.get(q, 0) }} mm</td>
<td>{{ '%.4f' % r.sigma_mm.get(q, 0) }} mm</td></tr>{% endfor %}</table>
<p class="small">t = {{ '%g' % r.spec.thickness_mm }} mm; process: {{ r.spec.process }};
source: {{ r.spec.source }}. A point passes only where P(true value &gt; limit) ≤
{{ '%g' % (100 * r.risk) }} %; below confidence {{ '%g' % r.min_confidence }} it is not
measured, never passed.</p>
<p class="small" id="disclaimer">{{ r.disclaimer }}</p>
<h2>Result</h2><p>coverage {{ '%.1f' % r.coverage_pct }} %{% if r.unjudged %}; not judged
(no data): {{ r.unjudged | join(', ') }}{% endif %}</p>
<table><tr><th>quantity</th><th>min</th><th>median</th><th>p95</th><th>max</th></tr>
{% for q, s in r.stats.items() %}<tr><td>{{ q }}</td>{% if s %}<td>{{ '%.4f' % s.min_mm }}</td>
<td>{{ '%.4f' % s.median_mm }}</td><td>{{ '%.4f' % s.p95_mm }}</td>
<td>{{ '%.4f' % s.max_mm }}</td>{% else %}<td colspan="4">—</td>{% endif %}</tr>{% endfor %}
</table>
{% if r.straightness %}<p>against the reference: max {{ '%.4f' % r.straightness.max_mm }} mm,
RMS {{ '%.4f' % r.straightness.rms_mm }} mm</p>{% endif %}
<h2>Stretches out of window</h2>
{% if listed %}<table id="stretches"><tr><th>quantity</th><th>from (mm)</th>
<th>to (mm)</th><th>worst (mm)</th><th>limit (mm)</th></tr>{% for w in listed %}
<tr><td>{{ w.quantity }}</td><td>{{ '%.2f' % w.from_mm }}</td><td>{{ '%.2f' % w.to_mm }}</td>
<td>{{ '%.4f' % w.worst_mm }}</td><td>{{ '%.4f' % w.limit_mm }}</td></tr>{% endfor %}
</table>{% if left_out %}<p class="small" id="left-out">{{ r.stretches | length }} stretches
out of window: the {{ listed | length }} worst are listed, {{ left_out }} more are in the CSV
and JSON reports (every point and stretch).</p>{% endif %}{% else %}<p>none</p>{% endif %}
<h2>Along the seam</h2>
{% for f in figures %}<div class="plot" id="{{ f.id }}"></div>{% endfor %}
{% if spc %}<h2>Across parts of seam “{{ spc.seam }}” ({{ spc.parts | length }} parts)</h2>
<table id="spc"><tr><th>quantity</th><th>mean</th><th>σ within</th><th>limit</th><th>Cpk</th>
<th></th></tr>{% for c in spc.charts %}<tr><td>{{ c.quantity }} ({{ c.statistic }})</td>
<td>{{ '%.4f' % c.mean_mm }}</td><td>{{ '%.4f' % c.sigma_within_mm if c.sigma_within_mm
is not none else '—' }}</td><td>{{ c.usl_mm if c.usl_mm is not none else '—' }}</td>
<td>{{ '%.2f' % c.cpk if c.cpk is not none else '—' }}</td><td>{{ c.reason }}</td></tr>
{% endfor %}</table>
{% for f in spc_figures %}<div class="plot" id="{{ f.id }}"></div>{% endfor %}{% endif %}
<script>const FIGURES = {{ figures_json | safe }};
for (const f of FIGURES) Plotly.newPlot(f.id, f.data, f.layout, {staticPlot: false,
  displaylogo: false, responsive: true});
document.body.dataset.plotted = String(FIGURES.length);</script>
</body></html>
""")


#: the file runs only its own inline script and fetches nothing (no network at all)
CSP = ("default-src 'none'; script-src 'unsafe-inline' 'unsafe-eval'; "
       "style-src 'unsafe-inline'; img-src data: blob:; font-src data:")


def _script_safe(obj: Any) -> str:
    """JSON that cannot close the ``<script>`` it sits in."""
    return json.dumps(obj, allow_nan=False).replace("<", "\\u003c").replace(
        ">", "\\u003e").replace("&", "\\u0026").replace("\u2028", "\\u2028").replace(
        "\u2029", "\\u2029")


def html_report(report: InspectionReport, spc: SpcReport | None = None) -> bytes:
    figures, spc_figures = _figures(report), _spc_figures(spc)
    listed, left_out = listed_stretches(report)
    return _TEMPLATE.render(csp=CSP, r=report, t=report.traceability, spc=spc, figures=figures,
                            listed=listed, left_out=left_out,
                            spc_figures=spc_figures,
                            figures_json=_script_safe(figures + spc_figures),
                            plotly_js=_plotly_js().replace("</script", "<\\/script")
                            ).encode()
