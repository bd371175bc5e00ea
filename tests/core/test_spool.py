"""The detections' log on disk gives back exactly what was appended, in order, also while
a writer goes on, and keeps nothing per record in memory."""

import threading
import tracemalloc

import numpy as np
import pytest

from core.formats.pathfile import Detection, RawPoints
from core.teach.spool import DetectionLog


def _detection(k: int, rng: np.random.Generator) -> Detection:
    if k % 7 == 3:
        return Detection(k, False, np.zeros((0, 2)))
    n = int(rng.integers(1, 500))
    return Detection(k, True, rng.uniform(-1e4, 1e4, (n, 2)))


def test_the_log_gives_back_every_detection_exactly():
    rng = np.random.default_rng(0)
    written = [_detection(k, rng) for k in range(300)]
    log = DetectionLog()
    for d in written:
        log.append(d)
    assert len(log) == 300
    back = list(log)
    assert [d.frame for d in back] == [d.frame for d in written]
    assert [d.valid for d in back] == [d.valid for d in written]
    for a, b in zip(back, written, strict=True):
        np.testing.assert_array_equal(a.seam_px, b.seam_px.reshape(-1, 2))
    assert len(list(log)) == 300  # (read twice)
    log.close()


def test_reading_while_appending_sees_whole_records():
    rng = np.random.default_rng(1)
    log = DetectionLog()
    done = threading.Event()

    def writer() -> None:
        for k in range(2000):
            log.append(_detection(k, rng))
        done.set()

    t = threading.Thread(target=writer)
    t.start()
    while not done.is_set():
        frames = [d.frame for d in log]
        assert frames == list(range(len(frames)))  # whole records, in order
    t.join()
    assert [d.frame for d in log] == list(range(2000))


def test_memory_does_not_grow_with_the_records():
    rng = np.random.default_rng(2)
    log = DetectionLog()
    px = rng.uniform(0, 1600, (400, 2))  # a groove's curve, every 4 px
    for k in range(100):
        log.append(Detection(k, True, px))
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    for k in range(100, 5100):  # 5000 curves of 6.4 kB: 32 MB in memory
        log.append(Detection(k, True, px))
    grown = tracemalloc.get_traced_memory()[0] - base
    tracemalloc.stop()
    assert grown < 200_000, grown
    assert len(log) == 5100


def _chunk(k: int, rng: np.random.Generator) -> RawPoints:
    n = 0 if k % 11 == 5 else int(rng.integers(1, 30))
    step = np.where(rng.random(n) < 0.3, np.nan, rng.normal(0, 0.2, n))
    return RawPoints(rng.normal(0, 100, (n, 3)), rng.normal(0, 1, (n, 3)),
                     np.full(n, 0.01 * k), np.full(n, k, np.int64), rng.uniform(0, 0.1, n),
                     rng.uniform(0, 5, n), rng.uniform(0, 1, n), step)


def _same(a, b) -> None:
    for f in ("p", "n", "t", "frame", "width", "weight", "confidence", "step"):
        x, y = getattr(a, f), getattr(b, f)
        assert x.dtype == y.dtype, f
        np.testing.assert_array_equal(x, y, err_msg=f)


def test_the_raw_log_gives_back_every_chunk_with_its_refinements_exactly():
    """Chunks appended final or open, open ones replaced (or kept) out of order as their
    pairing windows close: every view reads back exactly the chunks as they were then —
    by index, by slice, concatenated by runs of indices — and the final ones are on disk,
    not in memory."""
    from core.formats.pathfile import RawPoints
    from core.teach.spool import RawLog, concat_chunks

    rng = np.random.default_rng(3)
    log = RawLog()
    expected: list[RawPoints] = []
    open_slots: list[int] = []
    views = []
    for k in range(400):
        chunk = _chunk(k, rng)
        final = k % 3 == 0
        index = log.append(chunk, final=final)
        assert index == len(expected)
        expected.append(chunk)
        if not final:
            open_slots.append(index)
        while len(open_slots) > 3 or (open_slots and rng.random() < 0.3):
            slot = open_slots.pop(int(rng.integers(len(open_slots))))
            if rng.random() < 0.5:
                expected[slot] = _chunk(1000 + slot, rng)
                log.replace(slot, expected[slot])
            else:
                log.replace(slot)  # it stands
        if k % 50 == 49:
            views.append((log.view(), list(expected)))
    for slot in open_slots:
        log.replace(slot)
    views.append((log.view(), list(expected)))
    for view, then in views:
        assert len(view) == len(then) and view.points == sum(len(c) for c in then)
        for i in (0, 1, len(then) // 2, len(then) - 1, -1):
            _same(view[i], then[i])
        for a, b in zip(view[3:40], then[3:40], strict=True):
            _same(a, b)
        index = np.sort(rng.choice(len(then), min(60, len(then) - 1), replace=False))
        _same(view.concat(index), RawPoints.concat([then[i] for i in index]))
        _same(concat_chunks(view), RawPoints.concat(then))
    final_view = views[-1][0]
    assert len(final_view._recent) == 0  # all final: all on disk
    with pytest.raises(IndexError, match="final"):
        log.replace(0, expected[0])
    log.close()


def test_the_raw_log_keeps_a_few_bytes_per_final_chunk_in_memory():
    from core.teach.spool import RawLog

    rng = np.random.default_rng(4)
    chunks = [_chunk(k, rng) for k in range(50)]
    log = RawLog()
    for c in chunks * 4:  # (the allocator settles)
        log.append(c)
    tracemalloc.start()
    before = tracemalloc.get_traced_memory()[0]
    for _ in range(40):
        for c in chunks:
            log.append(c)
    grown = tracemalloc.get_traced_memory()[0] - before
    tracemalloc.stop()
    data = 40 * sum(c.p.nbytes * 14 // 3 for c in chunks)  # the rows written to disk
    assert grown < 32 * 2000 and grown < 0.05 * data  # (the chunks' starts: 8 B each)
    log.close()
