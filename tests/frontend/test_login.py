"""The console's login limits on a driven clock: per address, doubling lockouts that end,
an overall limit over many addresses, a bounded memory of addresses."""

from __future__ import annotations

from frontend.login import LoginGuard


class Clock:
    def __init__(self) -> None:
        self.t = 1000.0

    def __call__(self) -> float:
        return self.t


def test_lockouts_per_address_double_and_end():
    clock = Clock()
    guard = LoginGuard("right", max_attempts=3, lockout_s=10.0, clock=clock)
    assert [guard.check("a", "x").tries_left for _ in range(2)] == [2, 1]
    third = guard.check("a", "x")
    assert not third and third.retry_after_s == 10.0
    assert not guard.check("a", "right")  # locked: even the right token
    assert guard.check("b", "right")  # another address is not
    clock.t += 10.5
    for _ in range(2):
        guard.check("a", "x")
    assert guard.check("a", "x").retry_after_s == 20.0  # the second lockout: doubled
    clock.t += 20.5
    assert guard.check("a", "right")  # over: the right token, and the count starts anew
    assert guard.check("a", "x").tries_left == 2


def test_an_overall_limit_over_many_addresses():
    clock = Clock()
    guard = LoginGuard("right", max_attempts=5, max_overall=10, window_s=60.0, clock=clock)
    for k in range(10):  # one wrong try each from 10 addresses
        assert guard.check(f"10.0.0.{k}", "x").tries_left == 4
    refused = guard.check("10.0.0.99", "right")
    assert not refused and "all browsers" in refused.reason and refused.retry_after_s > 0
    assert guard.failures == 10  # that one was not even compared
    clock.t += 61.0
    assert guard.check("10.0.0.99", "right")


def test_the_memory_of_addresses_is_bounded():
    guard = LoginGuard("right", max_addresses=100, max_overall=10**6, clock=Clock())
    for k in range(1000):
        guard.check(f"a{k}", "x")
    assert len(guard._by_address) == 100
