"""``seamteach serve`` refuses a configuration it cannot run safely, in one line."""

from __future__ import annotations

from typer.testing import CliRunner

from backend.cli import app

runner = CliRunner()


def test_an_empty_token_refuses_to_start_in_one_clean_line(tmp_path):
    r = runner.invoke(app, ["serve", "--data", str(tmp_path)],
                      env={"SEAMTEACH_API_TOKEN": "  "})
    assert r.exit_code == 2, r.output
    lines = [line for line in r.output.splitlines() if line.strip()]
    assert len(lines) == 1, r.output  # not pydantic's multi-line dump
    assert "SEAMTEACH_API_TOKEN" in lines[0] and "error" in lines[0]
    for noise in ("validation error", "pydantic", "input_value", "Value error"):
        assert noise not in r.output


def test_beyond_the_loopback_without_a_token_names_the_host(tmp_path):
    r = runner.invoke(app, ["serve", "--host", "0.0.0.0", "--data", str(tmp_path)],
                      env={"SEAMTEACH_API_TOKEN": None})
    assert r.exit_code == 2, r.output
    assert "0.0.0.0" in r.output and "SEAMTEACH_API_TOKEN" in r.output
    assert "validation error" not in r.output
