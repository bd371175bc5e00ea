"""The status texts of the console (markdown): the one-line hint what to do next in
every state, the state line, the live figures, and the end-of-teaching summary. Pure
functions of the engine's state (tests call them directly)."""

from __future__ import annotations

import numpy as np

from core.teach.session import SessionState
from core.vision.groove import GrooveDetection


def groove_line(groove: GrooveDetection | None) -> str:
    """The last LED frame's groove in one line: how much of it was measured (the rest
    bridged over scratches, tacks, glare), its mean confidence, and seam ends in view."""
    if groove is None:
        return "groove —"
    if not groove.valid:
        return f"groove not found: {groove.reason}"
    measured = ~np.asarray(groove.interpolated, bool)
    conf = np.asarray(groove.confidence, float)
    mean = float(conf.mean()) if conf.size else float(measured.mean())
    ends = [side for side, e in zip(("left", "right"), groove.ends, strict=True) if e]
    return (f"groove {100.0 * measured.mean():.0f} % measured · confidence {mean:.2f}"
            + (f" · seam ends in view ({', '.join(ends)})" if ends else ""))


#: what to do next, per session state (the status block's first line)
HINTS = {
    "idle": "Choose a source and press *Start teaching*.",
    "starting": "Starting… the sensor is being opened; *Stop* cancels.",
    "running": "Teaching: the path grows in the scene; *Stop* ends it and keeps the path.",
    "finishing": "Processing the path…",
    "done": "Done: name the path and *Save path*, then export it.",
    "error": "Stopped by an error (below): fix the source and start again.",
}


def headline(st: SessionState | None, generation: int, preparing: str = "") -> str:
    """The two lines above the tabs (markdown): what to do next in bold, then the state,
    the session and its source; while the vision kernels are prepared (``preparing``:
    how far), that."""
    if preparing and (st is None or st.finished):
        return (f"**{preparing[:1].upper()}{preparing[1:]}…**  \nStart teaching is offered "
                "once they are ready (a first run only)")
    if st is None:
        return f"**{HINTS['idle']}**  \nidle · no session yet"
    return f"**{HINTS.get(st.state, '')}**  \n{st.state} · session {generation} · {st.source}"


def status_markdown(st: SessionState | None, path_points: int, path_length_mm: float,
                    gap_mm: float, idle_note: str = "") -> str:
    """The figures under the Teach controls (markdown): rate and frames, stage timings,
    points and gap, tracking error; at a normal end the summary, else the groove line and
    the last problem."""
    if st is None:
        return f"no session yet{idle_note}"
    t = st.timings_ms
    stages = " · ".join(f"{k} {t[k]:.1f} ms" for k in ("groove", "laser", "fusion",
                                                        "tracking", "frame") if k in t)
    lines = [f"{st.fps:.1f} frames/s · frames {st.frames} (LED {st.led_frames}, "
             f"laser {st.laser_frames}, dropped {st.dropped})",
             stages or "no timings yet",
             f"points taught {path_points} · path {path_length_mm:.1f} mm · gap "
             + (f"{gap_mm:.3f} mm" if np.isfinite(gap_mm) else "—"),
             "tracking error " + (f"{st.tracking_error_mm:+.3f} mm"
                                  if np.isfinite(st.tracking_error_mm) else "—")]
    if st.state == "done" and st.path is not None:
        lines += summary_lines(st)  # a normal end: what was taught, not the last hiccup
    else:
        lines.append(groove_line(st.groove))
    if st.reason:
        lines.append(f"end: {st.reason}")
    if st.last_problem and st.state != "done":
        lines.append(f"last problem: {st.last_problem}")
    return "  \n".join(lines) + idle_note


def summary_lines(st: SessionState) -> list[str]:
    """The end-of-teaching summary: the path's length and points, the gap width's
    min/median/max, the share of bridged (low-confidence) points, the tracking error and
    the frames dropped."""
    path = st.path
    assert path is not None
    out = [f"**taught** {len(path)} points over {path.length_mm:.1f} mm"]
    w = path.width[np.isfinite(path.width)] if len(path.width) else np.zeros(0)
    if w.size:
        out.append(f"gap width min {w.min():.3f} · median {np.median(w):.3f} · max "
                   f"{w.max():.3f} mm")
    if len(path.confidence) == len(path) and len(path):
        out.append(f"bridged {100.0 * float(np.mean(path.confidence < 0.5)):.0f} % of the "
                   f"path · mean confidence {float(np.mean(path.confidence)):.2f}")
    step = path.step[np.isfinite(path.step)] if len(path.step) else np.zeros(0)
    if step.size and float(np.median(step)) > 0.02:
        out.append(f"high-low step median {np.median(step):.3f} mm")
    err = np.array([e for _, e in st.tracking])
    out.append("tracking error RMS " + (f"{np.sqrt(np.mean(err**2)):.3f} mm" if err.size
                                        else "—") + f" · frames dropped {st.dropped}")
    return out
