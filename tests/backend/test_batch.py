"""``seamteach batch``: an archive re-taught on a local Dask cluster (and on an existing one
by address), resumable, scored against ground truth, a broken recording a row with its
reason; the regression report between two runs, worst first."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from backend.cli import app
from core.archive.reteach import COLUMNS, apply_overrides
from core.formats.pathfile import load_path
from core.sim.record import record
from core.sim.workpieces import make_workpiece
from core.teach.session import TeachingSession, TeachParams, result_document
from core.teach.sources import RecordingSource

runner = CliRunner()
pytestmark = pytest.mark.database_free


@pytest.fixture(scope="module")
def archive(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("archive")
    record(make_workpiece("flat", seed=1), root / "cell-a" / "flat-1", frames=30, seed=1)
    record(make_workpiece("s_curve", seed=2), root / "cell-a" / "s-2", frames=40, seed=2)
    record(make_workpiece("flat", seed=3), root / "cell-b" / "flat-3", frames=30, seed=3)
    broken = root / "cell-b" / "broken"
    shutil.copytree(root / "cell-b" / "flat-3", broken)
    (broken / "frames.jsonl").write_text('{"index": 0, "t": 0.0, "light": "led"}\n')
    return root


def _segment_distance(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Each point's distance to the polyline, brute force over all segments."""
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.clip(np.einsum("psk,sk->ps", points[:, None, :] - a[None], ab) /
                np.einsum("sk,sk->s", ab, ab)[None], 0.0, 1.0)
    nearest = a[None] + t[..., None] * ab[None]
    return np.linalg.norm(points[:, None, :] - nearest, axis=2).min(axis=1)


def _summary(out: Path) -> dict:
    return json.loads((out / "summary.json").read_text())


def test_an_archive_is_retaught_scored_and_resumed(archive, tmp_path) -> None:
    out = tmp_path / "run-a"
    r = runner.invoke(app, ["batch", "replay", str(archive), "--out", str(out),
                            "--workers", "2"])
    assert r.exit_code == 0, r.output
    assert "Dask dashboard: http://127.0.0.1:" in r.output
    assert "4 recordings, 0 done before with these settings, 4 to re-teach" in r.output
    doc = _summary(out)
    assert doc["format"] == "seamteach-batch/1" and (doc["ok"], doc["failed"]) == (3, 1)
    rows = {row["recording"]: row for row in doc["rows"]}
    assert set(rows) == {"cell-a/flat-1", "cell-a/s-2", "cell-b/flat-3", "cell-b/broken"}
    broken = rows["cell-b/broken"]
    assert broken["status"] == "error" and "frames.jsonl" in broken["reason"]
    # every good recording: the path `seamteach replay` teaches, scored against its truth
    for rel in ("cell-a/flat-1", "cell-a/s-2", "cell-b/flat-3"):
        row = rows[rel]
        src = RecordingSource(archive / rel)
        session = TeachingSession(src)
        st = session.run()
        path = load_path(out / "paths" / f"{rel}.json")
        assert np.abs(path.p - st.path.p).max() < 1e-4
        # the worker streamed the detections into the text: the document built whole
        stored = json.loads((out / "paths" / f"{rel}.json").read_text())
        whole = json.loads(json.dumps(result_document(session, st,
                                                      {"batch": stored["batch"]})))
        for d in (stored, whole):  # (this run's speed)
            del d["statistics"]["fps"], d["statistics"]["timings_ms"]
        assert stored == whole and len(stored["detections"]) == st.led_frames > 10
        assert row["frames"] == st.frames and row["points"] == len(st.path)
        seam = np.asarray(src.recording.ground_truth()["seam"], float)
        dist = _segment_distance(st.path.p, seam)
        assert row["rms_mm"] == pytest.approx(np.sqrt(np.mean(dist**2)), abs=2e-5)
        assert row["worst_mm"] == pytest.approx(dist.max(), abs=2e-5) and row["worst_mm"] < 0.02
        width = st.path.width[np.isfinite(st.path.width)]
        assert row["gap_median_mm"] == pytest.approx(np.median(width), abs=1e-5)
        assert row["normal_rms_deg"] < 0.5
    with open(out / "summary.csv", newline="") as f:
        table = list(csv.DictReader(f))
    assert tuple(table[0]) == COLUMNS and len(table) == 4
    # a rerun skips what is done with the same settings (the broken one is tried again)
    stamp = (out / "paths" / "cell-a" / "s-2.json").stat().st_mtime_ns
    r = runner.invoke(app, ["batch", "replay", str(archive), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert "3 done before with these settings, 1 to re-teach" in r.output
    assert (out / "paths" / "cell-a" / "s-2.json").stat().st_mtime_ns == stamp
    again = _summary(out)["rows"]
    assert [x for x in again if x["status"] == "ok"] == \
        [x for x in doc["rows"] if x["status"] == "ok"]
    assert len(again) == 4
    # judged against a specification: the twin's gap is 0.06 mm everywhere, so a 0.05 mm
    # limit fails every recording from its start and a 0.1 mm one nowhere; the tack welds
    # bridge the gap (not measured), so these short seams stay under 95 % coverage
    for limit, stretches in ((0.05, True), (0.1, False)):
        spec = tmp_path / "spec.json"
        spec.write_text(json.dumps({"name": "g", "thickness_mm": 1.0,
                                    "limits": {"gap": {"constant_mm": limit}}}))
        r = runner.invoke(app, ["batch", "replay", str(archive), "--out", str(out),
                                "--spec", str(spec)])
        assert r.exit_code == 0, r.output
        judged = {x["recording"]: x for x in _summary(out)["rows"]}
        for rel in ("cell-a/flat-1", "cell-a/s-2", "cell-b/flat-3"):
            row = judged[rel]
            assert row["verdict"] == "no-go", row
            assert row["gap_max_mm"] == pytest.approx(0.06, abs=0.01)
            assert row["out_of_window"].startswith("gap 0–") == stretches, row
            if not stretches:
                p = load_path(out / "paths" / f"{rel}.json").processed()
                seen = np.isfinite(p.width) & (p.confidence >= 0.5)
                assert f"only {100 * seen.mean():.1f} % of the seam measured" in \
                    row["verdict_reason"]
        assert judged["cell-b/broken"]["verdict"] is None
        assert "0 go, 3 no-go" in r.output


def test_settings_make_another_run_and_the_regression_report_is_worst_first(
        archive, tmp_path) -> None:
    from distributed import LocalCluster

    a, b = tmp_path / "a", tmp_path / "b"
    assert runner.invoke(app, ["batch", "replay", str(archive), "-o", str(a),
                               "--workers", "1"]).exit_code == 0
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster:  # an existing cluster, by address
        r = runner.invoke(app, ["batch", "replay", str(archive), "-o", str(b),
                                "--scheduler", cluster.scheduler_address,
                                "--set", "groove.mode=paper"])
    assert r.exit_code == 0, r.output
    rows_b = {row["recording"]: row for row in _summary(b)["rows"]}
    assert _summary(b)["settings"] == {"groove.mode": "paper"}
    report_file = tmp_path / "report.json"
    r = runner.invoke(app, ["batch", "compare", str(a), str(b), "--out", str(report_file)])
    assert r.exit_code == 0, r.output
    report = json.loads(report_file.read_text())
    assert report[0]["recording"] == "cell-b/broken"
    assert report[0]["status"].startswith("failed in A:")
    compared = report[1:]
    assert [x["status"] for x in compared] == ["compared"] * 3
    assert [x["max_mm"] for x in compared] == sorted((x["max_mm"] for x in compared),
                                                     reverse=True)
    for x in compared:  # B's points against A's polyline, computed here independently
        pa = load_path(a / "paths" / f"{x['recording']}.json").p
        pb = load_path(b / "paths" / f"{x['recording']}.json").p
        d = _segment_distance(pb, pa)
        assert x["max_mm"] == pytest.approx(d.max(), abs=1e-5)
        assert x["rms_mm"] == pytest.approx(np.sqrt(np.mean(d**2)), abs=1e-5)
        assert x["points_b"] == rows_b[x["recording"]]["points"]
    assert compared[0]["max_mm"] > 0.0  # the paper's detector teaches another path


def test_bad_settings_are_refused_naming_them(archive, tmp_path) -> None:
    r = runner.invoke(app, ["batch", "replay", str(archive), "-o", str(tmp_path / "x"),
                            "--set", "groove.windw=6"])
    assert r.exit_code == 2 and "windw" in r.output
    r = runner.invoke(app, ["batch", "replay", str(archive), "-o", str(tmp_path / "x"),
                            "--set", "groove.window=wide"])
    assert r.exit_code == 2 and "'wide' is not a int" in r.output
    r = runner.invoke(app, ["batch", "replay", str(archive), "-o", str(tmp_path / "x"),
                            "--set", "novalue"])
    assert r.exit_code == 2 and "NAME=VALUE" in r.output
    assert not (tmp_path / "x").exists()
    r = runner.invoke(app, ["batch", "replay", str(archive), "-o", str(tmp_path / "x"),
                            "--scheduler", "tcp://127.0.0.1:1", "--connect-timeout", "1"])
    assert r.exit_code == 1 and "no Dask scheduler at tcp://127.0.0.1:1" in r.output


def test_overrides_reach_nested_settings_with_their_types() -> None:
    cfg = apply_overrides(TeachParams(), {"groove.window": "6", "pair_window_frames": "2.5",
                                          "groove.mode": "paper"})
    assert cfg.groove.window == 6 and cfg.pair_window_frames == 2.5
    assert cfg.groove.mode == "paper" and cfg.stripes == TeachParams().stripes
    with pytest.raises(ValueError, match="one of improved, paper"):
        apply_overrides(TeachParams(), {"groove.mode": "best"})
    with pytest.raises(ValueError, match="name one of its settings"):
        apply_overrides(TeachParams(), {"groove": "1"})
