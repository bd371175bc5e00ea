"""The path document written from a detections log one detection at a time: the same
bytes as the document built whole (``json.dumps`` of :func:`path_document`), in memory
for one detection instead of ten times the whole text."""

from __future__ import annotations

import json
import tracemalloc

import numpy as np
import pytest

from core.formats.pathfile import (
    Detection,
    ProcessedPath,
    RawPoints,
    document_text,
    path_document,
    path_from_document,
    save_path,
)
from core.teach.spool import DetectionLog


def _path(m: int = 30) -> ProcessedPath:
    s = np.linspace(0.0, 50.0, m)
    p = np.c_[s, 0.1 * np.sin(s), np.zeros(m)]
    tangent = np.tile([1.0, 0.0, 0.0], (m, 1))
    n = np.tile([0.0, 0.0, 1.0], (m, 1))
    width = np.where(np.arange(m) % 5 == 0, np.nan, 0.05)
    return ProcessedPath(p, tangent, n, width, s / 38.0, np.arange(m, dtype=np.int64))


def _raw(k: int = 40) -> RawPoints:
    rng = np.random.default_rng(1)
    return RawPoints(rng.normal(0, 10, (k, 3)), np.tile([0.0, 0.0, 1.0], (k, 1)),
                     np.linspace(0, 1, k), np.arange(k, dtype=np.int64),
                     rng.uniform(0, 0.1, k), np.ones(k))


def _detections(count: int, points: int = 400) -> list[Detection]:
    rng = np.random.default_rng(2)
    return [Detection(k, k % 7 != 3, rng.uniform(0, 1600, (points, 2)) if k % 7 != 3
                      else np.zeros((0, 2))) for k in range(count)]


def _dumps(doc: dict) -> str:
    return json.dumps(doc, separators=(",", ":"))


@pytest.mark.parametrize("meta", [None, {"source": "test", "statistics": {"frames": 9}}])
def test_the_streamed_text_is_the_whole_documents(meta):
    path, raw, dets = _path(), _raw(), _detections(25)
    whole = _dumps(path_document(path, dets, raw, meta))
    head = path_document(path, (), raw, meta)
    assert head["detections"] == []
    assert "".join(document_text(head, dets)) == whole
    log = DetectionLog()  # from the session's log on disk
    for d in dets:
        log.append(d)
    assert "".join(document_text(head, log)) == whole
    # a document without the entry: appended last, as a dict update would
    bare = {k: v for k, v in head.items() if k != "detections"}
    assert "".join(document_text(bare, dets)) == _dumps({**bare, "detections":
                                                         path_document(path, dets, None)
                                                         ["detections"]})
    assert "".join(document_text(head, [])) == _dumps(head)
    with pytest.raises(TypeError, match="strings"):
        "".join(document_text({1: 2}, []))


def test_saving_with_the_detections_streamed_writes_the_same_bytes(tmp_path):
    path, raw, dets = _path(), _raw(), _detections(25)
    doc = path_document(path, dets, raw, {"source": "test"})
    whole = save_path(doc, tmp_path / "whole.json").read_bytes()
    streamed = save_path(path_document(path, (), raw, {"source": "test"}),
                         tmp_path / "streamed.json", dets).read_bytes()
    assert streamed == whole
    back = path_from_document(json.loads(streamed))
    assert [d.frame for d in back.detections] == [d.frame for d in dets]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["streamed.json", "whole.json"]


def test_a_failed_streamed_save_leaves_the_old_file(tmp_path):
    out = tmp_path / "p.json"
    out.write_text("old")

    def broken():
        yield from _detections(3)
        raise OSError("disk gone")

    with pytest.raises(OSError, match="disk gone"):
        save_path(path_document(_path(), (), None), out, broken())
    assert out.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["p.json"]


def test_a_long_runs_document_is_written_in_memory_for_one_detection(tmp_path):
    """2000 detections of 400 points (a groove every 4 px): 13 MB of text. Built whole,
    the document's lists take about ten times that; streamed, a few of its detections."""
    log = DetectionLog()
    for d in _detections(2000):
        log.append(d)
    head = path_document(_path(), (), _raw())
    tracemalloc.start()
    out = save_path(head, tmp_path / "long.json", log)
    streamed_peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    size = out.stat().st_size
    assert size > 10_000_000
    assert streamed_peak < 225_000, streamed_peak  # (150 kB measured)
    tracemalloc.start()  # the baseline: the document built whole, then its text
    text = _dumps(path_document(_path(), log, _raw()))
    whole_peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert len(text) == size and whole_peak > 8 * size, (whole_peak, size)  # (9.8× measured)
