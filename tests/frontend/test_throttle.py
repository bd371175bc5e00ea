"""The console's one rate limit, on a driven clock (no wall time)."""

from __future__ import annotations

from frontend.throttle import Throttle


def test_a_key_goes_at_most_once_per_interval_and_urgent_goes_at_once() -> None:
    now = [100.0]
    t = Throttle({"led": 0.15, "path": 0.2}, clock=lambda: now[0])
    assert t.due("led")  # the first one at once
    assert not t.due("led")
    now[0] += 0.1
    assert not t.due("led") and t.due("path")  # keys apart
    assert t.due("led", urgent=True)  # the end of a session: at once
    now[0] += 0.149
    assert not t.due("led")  # (the urgent one counts as sent)
    now[0] += 0.002
    assert t.due("led")
    assert t.due("stage") and t.due("stage")  # no interval: always
