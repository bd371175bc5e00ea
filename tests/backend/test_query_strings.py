"""Every query parameter of every route, given hostile text: never a 500, and every
response body strict JSON (no bare ``NaN`` / ``Infinity``, which no JSON parser but
Python's takes)."""

from __future__ import annotations

import json
import math

import httpx
import pytest

from tests.backend.conftest import LiveServer, make_settings

HOSTILE = ("nan", "NaN", "inf", "-inf", "Infinity", "1e400", "-1e400", "-1", "0",
           "99999999999999999999999", "", "x" * 3000, "1e-320", "\u0000", "true")


def strict_json(text: str) -> object:
    """``text`` parsed as strict JSON (ValueError on NaN, Infinity or -Infinity)."""
    def refuse(name: str) -> object:
        raise ValueError(f"not JSON: {name}")
    return json.loads(text, parse_constant=refuse)


def test_strict_json_refuses_what_python_writes():  # the checker itself can fail
    with pytest.raises(ValueError):
        strict_json(json.dumps({"input": math.nan}))
    assert strict_json('{"input": "nan"}') == {"input": "nan"}


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    with LiveServer(make_settings(tmp_path_factory.mktemp("queries"))) as srv:
        yield srv


def _operations(url: str) -> list[tuple[str, str, list[str]]]:
    spec = httpx.get(f"{url}/openapi.json").json()
    out = []
    for path, item in spec["paths"].items():
        for method, op in item.items():
            names = [p["name"] for p in op.get("parameters", []) if p["in"] == "query"]
            if names:
                out.append((method.upper(), path, names))
    return out


def test_every_query_parameter_refuses_hostile_text(server):
    operations = _operations(server.url)
    assert len(operations) >= 12  # the routes with query parameters were found
    failures: list[str] = []
    tried = 0
    with httpx.Client(base_url=server.url, timeout=60) as c:
        for method, path, names in operations:
            concrete = path.replace("{path_id}", "1").replace("{spec_id}", "1") \
                .replace("{version}", "1").replace("{capture_id}", "1") \
                .replace("{name}", "x").replace("{recording}", "x")
            for name in names:
                for value in HOSTILE:
                    tried += 1
                    where = f"{method} {concrete}?{name}={value[:20]!r}"
                    try:  # (a valid stream runs forever: its status and headers only)
                        with c.stream(method, concrete, params={name: value}) as r:
                            kind = r.headers.get("content-type", "")
                            body = b""
                            if "event-stream" not in kind:
                                body = r.read()
                    except httpx.TransportError as exc:
                        failures.append(f"{where}: {exc!r}")
                        continue
                    if r.status_code >= 500:
                        failures.append(f"{where} → {r.status_code}: {body[:200]!r}")
                    elif "json" in kind:
                        try:
                            strict_json(body.decode())
                        except ValueError as exc:
                            failures.append(f"{where}: {exc}: {body[:200]!r}")
    assert tried > 200
    assert not failures, "\n".join(failures[:20])


def test_a_validation_error_of_a_non_finite_body_is_strict_json(server):
    with httpx.Client(base_url=server.url) as c:
        r = c.put("/api/cell", content='{"speed_mm_s": NaN, "robot": {"model": Infinity}}',
                  headers={"content-type": "application/json"})
        assert r.status_code in (401, 422), r.text
        r = c.post("/api/specs", content='{"name": "x", "thickness_mm": NaN, '
                   '"gap_max_mm": Infinity}', headers={"content-type": "application/json"})
    assert r.status_code == 422
    body = strict_json(r.text)
    assert isinstance(body, dict) and body["detail"]
