"""The live path in chunks against the whole-path processing and the true seam; the
voxel cloud; the workpiece's surface mesh against its height function."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from core.formats.pathfile import RawPoints
from core.geometry.cloud import VoxelCloud
from core.sim.workpieces import make_workpiece
from core.teach.compare import compare_paths
from core.teach.livepath import LivePath, split_path
from core.teach.path import process
from tests.conftest import closed_loop_run


@pytest.mark.parametrize("name", ["corner", "saddle"])
def test_live_chunks_match_the_whole_path_and_the_truth(name: str) -> None:
    wp, state, _ = closed_loop_run(name)
    live = LivePath(chunk_mm=20.0)
    sizes = []
    for i in range(1, len(state.raw) + 1):
        changed = live.update(state.raw[:i])
        sizes.append(len(changed))
    assert live.seen == len(state.raw)
    # a frame touches its own chunk, maybe the next, and re-links at most one more
    assert max(sizes) <= 4
    chunks = live.ordered()
    assert len(chunks) >= 4
    P = np.vstack([c.p for c in chunks])
    assert np.all(np.diff(P[:, 1]) > 0)  # one curve in y order, no overlap
    # each chunk starts where the one before it ended
    for a, b in itertools.pairwise(chunks):
        np.testing.assert_array_equal(b.lead, a.p[-1])
    whole = process(state.raw_points)
    truth, _ = wp.seam_truth(0.05)
    live_dev = compare_paths(truth, P)
    whole_dev = compare_paths(truth, whole.p)
    assert live_dev.max_mm < 0.03 and live_dev.rms_mm < 1.5 * whole_dev.rms_mm + 0.001
    assert abs(live.length_mm - whole.length_mm) < 2.0
    assert abs(live.points - len(whole)) <= len(chunks) + 2


def test_only_new_chunks_change_on_a_long_path() -> None:
    _, state, _ = closed_loop_run("flat")
    live = LivePath(chunk_mm=10.0)
    live.update(state.raw[:-3])
    before = {k: c for k, c in live.chunks.items()}
    changed = live.update(state.raw)
    newest = max(live.chunks)
    assert changed and all(c.key >= newest - 2 for c in changed)
    for k, c in live.chunks.items():  # untouched chunks are the very same objects
        if k not in {x.key for x in changed}:
            assert c is before[k]
    assert live.update(state.raw) == []  # nothing new, nothing to send


def test_split_path_matches_livepath_grid() -> None:
    _, state, _ = closed_loop_run("flat")
    chunks = split_path(state.path, 10.0)
    assert sum(len(c) for c in chunks) == len(state.path)
    for c in chunks:
        assert np.all(np.floor(c.p[:, 1] / 10.0) == c.key)
    assert chunks[0].lead is None and all(c.lead is not None for c in chunks[1:])
    assert split_path(process(RawPoints.empty())) == []


def test_livepath_rejects_bad_chunk_size() -> None:
    with pytest.raises(ValueError):
        LivePath(chunk_mm=0)


def test_voxel_cloud_decimates_and_groups_by_chunk() -> None:
    rng = np.random.default_rng(1)
    cloud = VoxelCloud(voxel_mm=1.0, chunk_mm=10.0)
    pts = rng.uniform([0, 0, 0], [5, 25, 1], (5000, 3))
    grew = cloud.add(pts)
    assert grew == [0, 1, 2]
    # at most one point per 1 mm voxel: 5 × 25 × 1 voxels
    assert len(cloud) <= 125 and len(cloud) > 100
    for k in cloud.keys():
        assert np.all(np.floor(cloud.chunk(k)[:, 1] / 10.0) == k)
    assert cloud.add(pts) == []  # the same voxels again: nothing grows
    assert cloud.add(np.array([[np.nan, 0, 0]])) == []
    assert cloud.add(np.array([[0.5, 31.0, 0.5]])) == [3]
    small = VoxelCloud(voxel_mm=0.1, chunk_mm=100.0, max_per_chunk=50)
    small.add(pts)
    assert len(small) == 50


def test_surface_mesh_lies_on_the_true_surface() -> None:
    wp = make_workpiece("saddle")
    verts, faces = wp.surface_mesh(half_width=10.0, step=2.0)
    assert faces.max() < len(verts) and faces.shape[1] == 3
    # back in the part frame every vertex is on the height field
    T = np.linalg.inv(wp.T_work_part)
    p_part = verts.astype(float) @ T[:3, :3].T + T[:3, 3]
    np.testing.assert_allclose(p_part[:, 2], wp.part.height(p_part[:, 0], p_part[:, 1]),
                               atol=1e-4)
    # faces turn toward the surface normal (out of the material)
    a, b, c = (verts[faces[:, i]].astype(float) for i in range(3))
    fn = np.cross(b - a, c - a)
    centre = (a + b + c) / 3
    cp = centre @ T[:3, :3].T + T[:3, 3]
    n_work = wp.part.normal(cp[:, 0], cp[:, 1]) @ wp.T_work_part[:3, :3].T
    assert np.all(np.einsum("ij,ij->i", fn, n_work) > 0)
