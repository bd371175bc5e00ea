"""Strict JSON out: what Python's ``json`` writes of a NaN is no JSON at all."""

from __future__ import annotations

import json
import math

import pytest

from core.formats.jsonvalues import finite_for_json, strict_dumps


def test_non_finite_numbers_become_their_names():
    doc = {"a": math.nan, "b": [math.inf, -math.inf, 1.5, (2, math.nan)], "c": "x"}
    text = strict_dumps(doc)
    parsed = json.loads(text, parse_constant=lambda name: pytest.fail(name))
    assert parsed == {"a": "NaN", "b": ["Infinity", "-Infinity", 1.5, [2, "NaN"]], "c": "x"}
    assert finite_for_json(3) == 3 and finite_for_json(None) is None


def test_ascii_escaping_keeps_a_lone_surrogate_writable():
    text = strict_dumps({"s": "\ud800é"}, ensure_ascii=True)
    assert text.isascii() and json.loads(text) == {"s": "\ud800é"}
