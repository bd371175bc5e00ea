"""A child never outlives its parent: the parent is SIGKILLed (no atexit, no cleanup) while
its child is busy in pure Python, not reading any pipe; the child must end on its own."""

from __future__ import annotations

import multiprocessing
import os
import signal
import time

import psutil

from core.children import end_children, end_with_parent


def _busy_child(watch: bool) -> None:
    if watch:
        end_with_parent()
    deadline = time.monotonic() + 120
    x = 0
    while time.monotonic() < deadline:  # busy: it reads no pipe that would tell it
        x += 1


def _parent(conn, watch: bool) -> None:
    ctx = multiprocessing.get_context("spawn")
    child = ctx.Process(target=_busy_child, args=(watch,), daemon=True)
    child.start()
    conn.send(child.pid)
    child.join()


def _orphan_lives(watch: bool) -> bool:
    """Start a parent that starts a busy child; SIGKILL the parent; is the child alive once
    the watch has had its chance (the child is reaped by init, so wait on psutil)?"""
    ctx = multiprocessing.get_context("spawn")
    mine, theirs = ctx.Pipe(duplex=False)
    parent = ctx.Process(target=_parent, args=(theirs, watch))
    parent.start()
    assert mine.poll(60), "the parent did not start its child"
    pid = mine.recv()
    child = psutil.Process(pid)
    os.kill(parent.pid, signal.SIGKILL)
    parent.join(10)
    try:
        child.wait(timeout=10)  # (raises TimeoutExpired while it runs)
        return False
    except psutil.TimeoutExpired:
        child.kill()
        return True


def test_a_child_that_watches_its_parent_ends_with_it():
    assert not _orphan_lives(watch=True)


def test_without_the_watch_the_busy_child_would_have_outlived_its_parent():
    # the control: the situation is real (the same busy child, no watch, stays)
    assert _orphan_lives(watch=False)


def test_end_with_parent_does_nothing_in_a_process_with_no_parent():
    assert end_with_parent() is False


def _sleeper() -> None:
    time.sleep(120)


def test_end_children_ends_those_of_the_prefix_only():
    ctx = multiprocessing.get_context("spawn")
    mine = ctx.Process(target=_sleeper, name="seamteach-test", daemon=True)
    other = ctx.Process(target=_sleeper, name="someone-else", daemon=True)
    mine.start()
    other.start()
    try:
        assert end_children("seamteach-test") == 1
        assert not mine.is_alive() and mine.exitcode is not None
        assert other.is_alive()
    finally:
        other.kill()
        other.join(10)

