"""The project's packaging: console script, container files (no Docker engine here)."""

import tomllib
from importlib.metadata import version
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from backend.cli import app

ROOT = Path(__file__).resolve().parents[1]


def test_version_option() -> None:
    result = CliRunner().invoke(app, ["--version"])
    assert result.exit_code == 0 and result.output.strip() == f"seamteach {version('seamteach')}"


def test_pyproject_declares_the_console_script_and_packages() -> None:
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert meta["project"]["scripts"]["seamteach"] == "backend.cli:main"
    assert meta["project"]["requires-python"] == ">=3.11"
    deps = " ".join(meta["project"]["dependencies"])
    for name in ("numpy", "opencv-python-headless", "scipy", "pydantic", "fastapi", "uvicorn",
                 "viser", "sqlalchemy", "typer", "rich"):
        assert name in deps, name


def test_compose_declares_service_ports_and_data_volume() -> None:
    compose = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    service = compose["services"]["seamteach"]
    assert service["build"] == "."
    assert service["ports"] == ["8000:8000"]  # the API and the console on one port
    # reachable from other machines: compose refuses to start without a token
    assert service["environment"]["SEAMTEACH_API_TOKEN"].startswith("${SEAMTEACH_API_TOKEN:?")
    mounts = [v.split(":") for v in service["volumes"]]
    assert ["seamteach-data", "/data"] in mounts
    assert "seamteach-data" in compose["volumes"]
    assert service["environment"]["SEAMTEACH_DATA_DIR"] == "/data"


def test_dockerfile_base_ports_and_command() -> None:
    lines = (ROOT / "Dockerfile").read_text().splitlines()
    assert lines[0] == "FROM python:3.11-slim"
    assert "EXPOSE 8000" in lines
    assert any(line.startswith("CMD") and "serve" in line for line in lines)
    assert 'VOLUME ["/data"]' in lines


def test_the_docker_command_refuses_to_start_without_a_token(tmp_path) -> None:
    """The image's command binds 0.0.0.0: without SEAMTEACH_API_TOKEN it must not run."""
    import os
    import shlex
    import subprocess
    import sys

    cmd = next(line for line in (ROOT / "Dockerfile").read_text().splitlines()
               if line.startswith("CMD"))
    argv = __import__("json").loads(cmd[len("CMD"):].strip())
    assert argv[:2] == ["seamteach", "serve"]
    env = {k: v for k, v in os.environ.items() if k != "SEAMTEACH_API_TOKEN"}
    env["SEAMTEACH_DATA_DIR"] = str(tmp_path)
    r = subprocess.run([sys.executable, "-m", "backend.cli", *argv[1:]], env=env,
                       capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert r.returncode == 2, shlex.join(argv) + r.stdout + r.stderr
    assert "SEAMTEACH_API_TOKEN" in r.stdout + r.stderr


def test_the_cluster_profile_adds_postgres_dask_and_a_console_on_them() -> None:
    """``docker compose --profile cluster up`` (no Docker here: the file is checked, and the
    commands its services run are run here with --help)."""
    import subprocess
    import sys

    compose = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    services = compose["services"]
    cluster = {name for name, s in services.items() if "cluster" in s.get("profiles", ())}
    assert cluster == {"postgres", "dask-scheduler", "dask-worker", "seamteach-cluster",
                       "batch"}
    assert "profiles" not in services["seamteach"]  # plain `up`: the console alone
    console = services["seamteach-cluster"]
    url = console["environment"]["SEAMTEACH_DATABASE_URL"]
    assert url.startswith("postgresql+psycopg://seamteach:") and "@postgres:5432/" in url
    assert console["depends_on"]["postgres"]["condition"] == "service_healthy"
    worker = services["dask-worker"]
    assert worker["command"][:3] == ["dask", "worker", "tcp://dask-scheduler:8786"]
    assert {"seamteach-archive:/archive:ro", "seamteach-results:/results"} <= \
        set(worker["volumes"]) and set(worker["volumes"]) == set(services["batch"]["volumes"])
    # the image has the extras these services need, and their commands exist
    assert '".[basler,batch,postgres,robots]"' in (ROOT / "Dockerfile").read_text()
    bin_dir = Path(sys.executable).parent
    for argv in (services["dask-scheduler"]["command"], worker["command"],
                 services["batch"]["command"]):
        exe = bin_dir / argv[0]
        flags = [a for a in argv[1:] if a.startswith("--")]
        r = subprocess.run([str(exe), *[a for a in argv[1:2] if not a.startswith("-")],
                            "--help"], capture_output=True, text=True, timeout=60)
        assert r.returncode == 0, r.stderr
        assert all(flag in r.stdout for flag in flags), (argv, r.stdout[:400])


def test_the_image_runs_unprivileged_with_a_healthcheck_and_no_open_dashboard() -> None:
    """No Docker engine here: the files are read, and the health check's command run
    against a real server."""
    import json
    import subprocess
    import sys

    text = (ROOT / "Dockerfile").read_text()
    users = [line.split()[1] for line in text.splitlines() if line.startswith("USER ")]
    assert users and users[-1] not in ("root", "0")
    assert text.index("USER ") > text.index("pip install")  # installed as root, run as not
    joined = text.replace("\\\n", " ")
    check = next(line for line in joined.splitlines() if line.startswith("HEALTHCHECK"))
    argv = json.loads(check[check.index("CMD") + 3:].strip())
    compose = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    for name, service in compose["services"].items():
        for port in service.get("ports", ()):
            if port.endswith(":8787"):  # the Dask dashboard: no authentication
                assert port.startswith("127.0.0.1:"), (name, port)
        env = service.get("environment", {})
        if "serve" in service.get("command", ()):
            assert env["SEAMTEACH_ALLOWED_HOSTS"].startswith("${SEAMTEACH_ALLOWED_HOSTS:?")
    # the health check's command, against a server on the port it names
    import tempfile

    from tests.backend.conftest import LiveServer, make_settings

    with tempfile.TemporaryDirectory() as tmp:
        srv = LiveServer(make_settings(Path(tmp)))
        code = argv[-1].replace("127.0.0.1:8000", f"127.0.0.1:{srv.port}")
        with srv:
            assert subprocess.run([sys.executable, "-c", code], timeout=30).returncode == 0
        assert subprocess.run([sys.executable, "-c", code], timeout=30,
                              capture_output=True).returncode != 0  # and fails when down


def _bench(name: str, monkeypatch):
    """A bench script as a module (its own helpers on the path)."""
    import importlib.util

    monkeypatch.syspath_prepend(str(ROOT / "bench"))
    spec = importlib.util.spec_from_file_location(name, ROOT / "bench" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _generated() -> dict[str, tuple[str, str, str]]:
    """bench → (its results in bench/results/, how it renders them, indent): the list
    bench/render_pages.py writes from."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("render_pages",
                                                  ROOT / "bench" / "render_pages.py")
    module = importlib.util.module_from_spec(spec)
    import sys

    sys.path.insert(0, str(ROOT / "bench"))
    try:
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(ROOT / "bench"))
    return module.BENCHES


GENERATED = _generated()
DOCUMENTS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


@pytest.mark.parametrize("name", sorted(GENERATED))
def test_the_figures_are_generated_from_the_bench_results(name, monkeypatch) -> None:
    """Each generated block, in whichever page holds it (exactly one), is exactly what its
    bench writes from its results in bench/results/ (figures are generated, never typed)."""
    import json

    module = _bench(name, monkeypatch)
    results, render, _ = GENERATED[name]
    doc = json.loads((ROOT / "bench" / "results" / f"{results}.json").read_text())
    pages = [p for p in DOCUMENTS if module.BEGIN in p.read_text()]
    assert len(pages) == 1, (module.BEGIN, pages)
    text = pages[0].read_text()
    start = text.index(module.BEGIN) + len(module.BEGIN)
    rendered = getattr(module, render)(doc)
    assert " ".join(text[start:text.index(module.END)].split()) == " ".join(rendered.split())


def test_every_block_in_the_pages_has_its_bench() -> None:
    """No block without a bench that writes it, and the README's picture exists."""
    import re

    marks = {m for p in DOCUMENTS for m in re.findall(r"<!-- ([\w-]+):begin -->",
                                                      p.read_text())}
    assert marks == {"heavy-session", "soak", "export", "vision", "start", "api-heavy",
                     "batch", "console", "calibrate", "accuracy", "robot-check",
                     "inspection", "guided-calibration", "camera", "throughput", "fast-teaching",
                     "memory", "heavy-limits", "first-run", "plc"}
    assert {results.replace("_", "-") for results, _, _ in GENERATED.values()} == marks
    assert "docs/console.png" in (ROOT / "README.md").read_text()
    assert (ROOT / "docs" / "console.png").is_file()
    assert len((ROOT / "README.md").read_text().splitlines()) < 130  # a first page


def test_the_benches_show_what_the_readme_claims() -> None:
    """The results behind the Security section: a live session keeps ≥ 90 % of its frame
    rate under two large comparisons; memory is flat over a shift while the untuned
    allocator's grows; every exported seam within 0.05 mm of the truth."""
    import json

    results = ROOT / "bench" / "results"
    heavy = json.loads((results / "heavy_session.json").read_text())
    assert heavy["runs"] >= 2 and heavy["ratio_apart"] >= 0.9
    soak = json.loads((results / "soak.json").read_text())
    tuned, baseline = soak["tuned"], soak["baseline"]
    assert tuned["rounds"] >= 40 and tuned["error_count"] == 0
    assert tuned["slope_mb_per_round"] <= 1.5  # a shift needs no restart
    assert tuned["last_quarter_mb"] <= 1.1 * tuned["first_quarter_mb"]
    # the untuned allocator's memory grows: its quarters' medians (robust to the RSS
    # spikes of single rounds that tilt a fitted slope either way) rise 3x the tuned's
    grew = baseline["last_quarter_mb"] - baseline["first_quarter_mb"]
    assert grew > 3 * max(tuned["last_quarter_mb"] - tuned["first_quarter_mb"], 10.0)
    assert baseline["slope_mb_per_round"] > tuned["slope_mb_per_round"]
    # the heavy requests: admitted, and nothing left running once the client has gone
    limits = json.loads((results / "heavy_limits.json").read_text())
    assert limits["four_at_once"] == {"200": 1, "429": 3}
    left = limits["export_check"]["left"]
    assert left["status"] is None and left["outcome"] == "cancelled"
    assert left["cpu_after_leaving_s"] <= 0.1 * limits["export_check"]["full"]["cpu_s"]
    assert limits["big"]["left"]["stopped_after_s"] <= 1.0 and limits["big"]["next_status"] == 200
    assert limits["big"]["full"]["peak_mb"] < limits["limits"]["memory_mb"]
    # a first run: prepared ahead, its first point as a warm server's (bound: 1.5×)
    first = json.loads((results / "first_run.json").read_text())
    assert first["runs"] >= 2 and first["ratio"] <= 1.5
    export = json.loads((results / "export.json").read_text())
    assert len(export["rows"]) == 13
    assert all(r["planned"]["pos_mm"] <= 0.05 for r in export["rows"])


def test_the_bench_results_show_what_the_pages_say(monkeypatch) -> None:
    """The claims the pages make in words about the results (no timing: speeds are the
    benches' to print, against their baselines): the accuracy figures are of held-out
    seeds; the batch re-taught every recording; the calibration reproduces OpenCV's own
    test and the defaults fit its photographs at least as well; the program check ran on
    every shipped model with a 1000-target seam it can reach."""
    import json

    results = ROOT / "bench" / "results"
    accuracy = json.loads((results / "accuracy.json").read_text())
    # every improved row meets the targets the tests hold the detector to (bench/accuracy.py
    # fails the run that misses one; a published miss fails here)
    bench_accuracy = _bench("accuracy", monkeypatch)
    assert [(r["workpiece"], r["seed"], bench_accuracy.misses(r)) for r in accuracy["rows"]
            if bench_accuracy.misses(r)] == []
    seeds = {int(s) for s in accuracy["seeds"]}
    assert len(seeds) >= 3 and not seeds & {0, 1, 2, 4, 5, 14}  # held out (bench/accuracy.py)
    batch = json.loads((results / "batch.json").read_text())
    assert batch["batch"]["failed"] == 0 and batch["batch"]["taught"] == batch["recordings"]
    cal = json.loads((results / "calibrate.json").read_text())
    assert len(cal["twin"]) >= 3 and "0" not in cal["twin"]  # held-out seeds
    sample, ours = cal["photos"]["OpenCV's test settings"], cal["photos"]["seamteach defaults"]
    ref = cal["opencv_reference"]
    assert abs(sample["rms_px"] - ref["rms_px"]) <= 0.01
    assert all(abs(sample[k] - ref[k]) <= 0.5 for k in ("fx", "fy", "cx", "cy"))
    assert ours["rms_px"] <= sample["rms_px"]
    # the predicted uncertainty holds: the twin's focal length within 3σ of the truth,
    # the half-split check on the photographs within 3σ
    assert all(t["fx_z"] <= 3.0 for t in cal["twin"].values())
    split = cal["half_split"]
    assert max(split["fx_diff_sigmas"], split["fy_diff_sigmas"],
               split["projection_ratio_max"]) <= 3.0
    check = json.loads((results / "robot_check.json").read_text())
    assert {r["robot"] for r in check["rows"]} == {"ur5e", "ur10e", "kr16_2", "irb140"}
    assert all(r["targets"] == 1000 and r["flags"] == [] for r in check["rows"])
    assert check["seeds"] and not set(check["seeds"]) & {0}
    inspection = json.loads((results / "inspection.json").read_text())
    assert len(inspection["seeds"]) >= 3 and not set(inspection["seeds"]) & {0, 1, 2, 7}
    assert len(inspection["rows"]) == 2 * len(inspection["seeds"])


def test_the_sim_plc_profile_serves_the_stage_the_console_is_told_of() -> None:
    """``docker compose --profile sim-plc up``: the simulated PLC on OPC UA's port with
    Sign & Encrypt and a user, its certificate in a volume; the console's stage settings
    empty by default (no stage) and read as unset; the command's flags exist."""
    import subprocess
    import sys

    from backend.settings import Settings

    compose = yaml.safe_load((ROOT / "docker-compose.yml").read_text())
    plc = compose["services"]["sim-plc"]
    assert plc["profiles"] == ["sim-plc"]
    argv = plc["command"]
    assert argv[:2] == ["seamteach", "sim-plc"] and "sign_encrypt" in argv
    assert "--user" in argv and "4840" in argv
    assert plc["environment"]["SEAMTEACH_SIM_PLC_PASSWORD"].startswith(
        "${SEAMTEACH_STAGE_PASSWORD:?")
    env = compose["services"]["seamteach"]["environment"]
    assert env["SEAMTEACH_STAGE_ENDPOINT"] == "${SEAMTEACH_STAGE_ENDPOINT:-}"
    s = Settings(stage_endpoint="", stage_password="", stage_user="")
    assert s.stage_endpoint is None and s.stage_password is None
    r = subprocess.run([str(Path(sys.executable).parent / "seamteach"), "sim-plc", "--help"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 0
    assert all(f in r.stdout for f in argv[2:] if f.startswith("--"))
