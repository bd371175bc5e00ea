"""Teaching through the simulated PLC over OPC UA against the in-process twin, in the same
run: the taught path against the truth on held-out seeds (closed loop, 2300 mm/min, the
PLC's 30 Hz trigger clock in real time), the frame → setpoint latency (a frame's latch
time to the acknowledged write of its correction), the latched position against the axis
model's truth, the frames a slow reader lost, and every injected fault detected with its
reason.

Prints the figures; with ``--write`` also ``bench/results/plc.json`` and the paragraph
of docs/cell.md (once its block is there: issue 44).

    python bench/plc.py [--seeds 20,21] [--faults 20] [--write]
"""

from __future__ import annotations

import argparse
import asyncio
import tempfile
import time
from pathlib import Path

import numpy as np
from _readme import publish

from core.formats.nodemap import default_node_map
from core.geometry.polyline import polyline_distance
from core.sim.plc import FAULTS, SimPlc
from core.sim.plc_source import PlcTwinSource, start_position
from core.sim.source import SimulatedSource
from core.sim.workpieces import make_workpiece
from core.stage.opcua import OpcUaStage, OpcUaStageOptions
from core.teach.session import TeachingSession

BEGIN, END = "<!-- plc:begin -->", "<!-- plc:end -->"
WORKPIECES = ("flat", "s_curve", "scratched", "high_low", "narrowing")
#: what each injected fault must be reported as
REASONS = {"estop": "E-stop pressed", "drive_fault": "PLC fault: drive fault",
           "following_error": "PLC fault: following error",
           "soft_limit": "PLC fault: soft limit", "skip_trigger": "trigger counter skipped",
           "stall": "travel position has stayed", "heartbeat": "the PLC's heartbeat stopped"}


def _stage(plc: SimPlc, pki: Path) -> OpcUaStage:
    stage = OpcUaStage(OpcUaStageOptions(endpoint=plc.endpoint, node_map=default_node_map(),
                                         user="seamteach", password="bench", pki_dir=pki))
    stage.connect()
    return stage


def _rms(d: np.ndarray) -> float:
    return float(np.sqrt(np.mean(d**2)))


def run(name: str, seed: int, pki: Path) -> dict[str, float]:
    wp = make_workpiece(name, seed=seed)
    seam, _ = wp.seam_truth()
    inproc = TeachingSession(SimulatedSource(make_workpiece(name, seed=seed), seed=seed)).run()
    assert inproc.state == "done" and inproc.path is not None, inproc.reason
    with SimPlc(users={"seamteach": "bench"}, pki_dir=pki / "plc",
                position=start_position(wp), params=None) as plc:
        stage = _stage(plc, pki / "client")
        st = TeachingSession(PlcTwinSource(wp, stage, seed=seed)).run()
        latency = np.array(stage.latencies_s)
        latches = [la for la in plc.latches]
        stage.close()
    assert st.state == "done" and st.path is not None, st.reason
    latch_err = np.array([la.travel - la.true_travel for la in latches])
    return {"inproc_rms_mm": _rms(polyline_distance(inproc.path.p, seam)),
            "plc_rms_mm": _rms(polyline_distance(st.path.p, seam)),
            "latency_median_ms": float(np.median(latency) * 1000),
            "latency_p99_ms": float(np.percentile(latency, 99) * 1000),
            "latch_rms_mm": _rms(latch_err), "latch_max_mm": float(np.abs(latch_err).max()),
            "lost_frames": int(st.dropped), "frames": int(st.frames)}


def _reset(endpoint: str) -> None:
    """The PLC's Reset method, called as a PLC's HMI would."""
    from asyncua import Client, ua

    from core.sim.plc import NAMESPACE_URI

    async def call() -> None:
        async with Client(endpoint, timeout=5) as c:
            ns = await c.get_namespace_index(NAMESPACE_URI)
            stage = await c.nodes.objects.get_child([f"{ns}:Stage"])
            await stage.call_method(ua.QualifiedName("Reset", ns))

    asyncio.run(call())


def faults(count: int, pki: Path) -> dict[str, dict[str, float]]:
    """Each fault injected ``count`` times into a moving stage: detected with its reason,
    and how long after the injection (s); the PLC reset by its method after each (an
    unencrypted session: security is not what this measures)."""
    out: dict[str, dict[str, float]] = {}
    with SimPlc(security="none") as plc:
        for kind in FAULTS:
            found, delays = 0, []
            for _ in range(count):
                stage = OpcUaStage(OpcUaStageOptions(endpoint=plc.endpoint,
                                                     node_map=default_node_map(),
                                                     security="none", pki_dir=pki))
                stage.connect()
                stage.enable()
                stage.start_travel(30.0 if plc.latches and plc.latches[-1].true_travel < 100
                                   else -30.0)
                stage.wait_for(lambda v: abs(v.get("travel_velocity") or 0.0) > 29.0, 5.0)
                t = time.monotonic()
                plc.inject(kind)
                reason = stage.wait_fault(10.0)
                if REASONS[kind] in reason:
                    found += 1
                    delays.append(time.monotonic() - t)
                stage.stop()
                stage.close()
                _reset(plc.endpoint)
            out[kind] = {"injected": count, "detected": found,
                         "median_s": float(np.median(delays)) if delays else float("nan")}
    return out


def paragraph(doc: dict) -> str:
    rows = doc["rows"]
    ratio = max(r["plc_rms_mm"] / r["inproc_rms_mm"] for r in rows)
    worst = max(rows, key=lambda r: r["plc_rms_mm"] / r["inproc_rms_mm"])
    faults_ = doc["faults"]
    detected = sum(f["detected"] for f in faults_.values())
    injected = sum(f["injected"] for f in faults_.values())
    return (f"`bench/plc.py` ({', '.join(doc['workpieces'])}, seeds "
            f"{', '.join(map(str, doc['seeds']))}; Basic256Sha256 Sign & Encrypt on "
            f"loopback): taught through the simulated PLC the path is within "
            f"{max(r['plc_rms_mm'] for r in rows):.4f} mm RMS of the truth at worst, "
            f"{ratio:.2f}× the in-process twin's in the same run at the worst "
            f"({worst['workpiece']} seed {worst['seed']}: {worst['plc_rms_mm']:.4f} against "
            f"{worst['inproc_rms_mm']:.4f} mm); frame → setpoint latency median "
            f"{np.median([r['latency_median_ms'] for r in rows]):.1f} ms, p99 "
            f"{max(r['latency_p99_ms'] for r in rows):.1f} ms at worst (one frame period: "
            f"33.3 ms); the latched position within "
            f"{max(r['latch_max_mm'] for r in rows) * 1000:.2f} µm of the axis model's truth "
            f"(the encoder's 0.5 µm counts); {sum(r['lost_frames'] for r in rows)} of "
            f"{sum(r['frames'] for r in rows)} frames lost to a slow reader; "
            f"{detected} of {injected} injected faults ({len(faults_)} kinds) detected with "
            f"their reason, median "
            f"{np.median([f['median_s'] for f in faults_.values()]):.2f} s after injection.")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="20,21")
    ap.add_argument("--faults", type=int, default=20)
    ap.add_argument("--write", action="store_true", help="publish the results")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        pki = Path(tmp)
        for name in WORKPIECES:
            for seed in seeds:
                r = run(name, seed, pki)
                rows.append({"workpiece": name, "seed": seed, **r})
                print(f"{name:<10} {seed:>3} in-process {r['inproc_rms_mm']:.4f} mm  PLC "
                      f"{r['plc_rms_mm']:.4f} mm  ratio "
                      f"{r['plc_rms_mm'] / r['inproc_rms_mm']:.2f}  latency median "
                      f"{r['latency_median_ms']:.1f} p99 {r['latency_p99_ms']:.1f} ms  latch "
                      f"max {r['latch_max_mm'] * 1000:.2f} µm  lost {r['lost_frames']}/"
                      f"{r['frames']}")
        found = faults(args.faults, pki)
    for kind, f in found.items():
        print(f"{kind:<16} {f['detected']}/{f['injected']} detected, median {f['median_s']:.2f} s")
    doc = {"workpieces": list(WORKPIECES), "seeds": seeds, "rows": rows, "faults": found}
    print(paragraph(doc))
    if args.write:
        publish("plc", doc, paragraph(doc))


if __name__ == "__main__":
    main()
