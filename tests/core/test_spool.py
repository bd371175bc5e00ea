"""The detections' log on disk gives back exactly what was appended, in order, also while
a writer goes on, and keeps nothing per record in memory."""

import threading
import tracemalloc

import numpy as np

from core.formats.pathfile import Detection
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
