"""Every figure the pages publish comes from a bench result that records the code it
measured (``bench/_provenance.py``: the commit and a hash per module it ran); a result
whose code has changed since is flagged here — it asks for ``make bench``, it does not
pass silently."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results"
sys.path.insert(0, str(ROOT / "bench"))
from _provenance import changed, combined, module_hash  # noqa: E402

sys.path.remove(str(ROOT / "bench"))


@pytest.mark.parametrize("result", sorted(p.name for p in RESULTS.glob("*.json")))
def test_a_published_result_measured_the_code_as_it_is(result):
    doc = json.loads((RESULTS / result).read_text())
    bench = f"bench/{result.removesuffix('.json')}.py"
    assert "provenance" in doc, f"{result}: no provenance (made before it was recorded): " \
        f"run `python {bench}` (or make bench)"
    prov = doc["provenance"]
    assert not prov["commit"].endswith("+changes"), \
        f"{result}: measured uncommitted code: commit, then run `python {bench}`"
    modules = prov["modules"]
    assert combined(modules) == prov["code_hash"]
    assert any(m.startswith(("core/", "calibration/", "backend/")) for m in modules), \
        f"{result}: measured no product code"
    stale = changed(prov)
    assert stale == [], f"{result} measured commit {prov['commit'][:12]}; the code it ran " \
        f"has changed since in {stale[:8]}{' …' if len(stale) > 8 else ''}: run " \
        f"`python {bench}` (make bench)"


def test_the_hash_follows_code_not_documentation(tmp_path):
    """A docstring, a comment or the layout changes nothing; a changed expression does."""
    base = tmp_path / "m.py"
    base.write_text('"""Doc."""\n\ndef f(x):\n    """What f does."""\n    return x + 1\n')
    same = tmp_path / "same.py"
    same.write_text('"""Other doc."""\n# a comment\n\n\ndef f(x):\n    return (x\n'
                    '            + 1)  # the same\n')
    other = tmp_path / "other.py"
    other.write_text('def f(x):\n    """What f does."""\n    return x + 2\n')
    assert module_hash(base) == module_hash(same) != module_hash(other)
