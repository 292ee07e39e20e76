"""Normalisation statistics (log-scaled parameters) and the bounded trajectory cache."""

from __future__ import annotations

import numpy as np
import pytest

from peach.data.dataset import TaskStore
from peach.data.normalize import Stats, compute_stats


def test_log_params_map_log_range_to_unit_interval():
    st = Stats([0.0], 1.0, [10.0, 0.0], [1000.0, 1.0], param_log=[True, False])
    out = st.params(np.array([100.0, 0.5]))
    np.testing.assert_allclose(out, [0.0, 0.0], atol=1e-6)  # geometric mean -> 0
    np.testing.assert_allclose(st.params(np.array([10.0, 1.0])), [-1.0, 1.0], atol=1e-6)
    # round trip through a saved dict (as in checkpoints)
    assert Stats.from_dict(st.to_dict()).param_log == [True, False]


def test_compute_stats_refuses_unknown_log_param(tiny_data):
    store = TaskStore(tiny_data / "deforming_block" / "tiny" / "train.h5")
    with pytest.raises(ValueError, match="no_such_param"):
        compute_stats(store, log_params=("no_such_param",))
    # Poisson ratios are negative too: log scaling is refused, naming the parameter
    with pytest.raises(ValueError, match="poisson_ratio"):
        compute_stats(store, log_params=("poisson_ratio",))


def test_cache_is_bounded(tiny_data):
    path = tiny_data / "deforming_block" / "tiny" / "train.h5"
    one = sum(a.nbytes for a in TaskStore(path).traj(0, 0).values())
    store = TaskStore(path, cache_bytes=int(2.5 * one))
    for j in range(store.n_traj(0)):
        store.traj(0, j)
    assert 1 <= len(store._traj) <= 3 and store._cached_bytes <= 2.5 * one + one
    np.testing.assert_array_equal(
        store.traj(0, 0)["mesh_pos"], TaskStore(path).traj(0, 0)["mesh_pos"]
    )
    compute_stats(store)  # streams without filling the cache further
    assert store._cached_bytes <= 2.5 * one + one


def test_disp_scale_is_rms_displacement_of_predicted_nodes(tiny_data):
    store = TaskStore(tiny_data / "deforming_block" / "tiny" / "train.h5")
    stats = compute_stats(store)
    sq, n = 0.0, 0
    for i in range(store.n_tasks):
        for j in range(store.n_traj(i)):
            rec = store.traj(i, j)
            x = stats.pos(rec["mesh_pos"]).astype(np.float64)
            free = rec["node_type"] == 0  # the block has no rigid bodies
            d = x[:, free] - x[:1, free]
            sq, n = sq + (d**2).sum(), n + d.size
    assert stats.disp_scale == pytest.approx(np.sqrt(sq / n), rel=1e-4)
    assert 0 < stats.disp_scale < 1
    # stats saved before the field existed (old checkpoints) load with the neutral scale
    old = {k: v for k, v in stats.to_dict().items() if k != "disp_scale"}
    assert Stats.from_dict(old).disp_scale == 1.0


def test_point_spacing_is_median_nearest_neighbour_distance(tiny_data):
    from peach.data.normalize import nearest_neighbour_spacing

    grid = np.stack(np.meshgrid(np.arange(4.0), np.arange(3.0)), -1).reshape(-1, 2) * 0.5
    padded = np.concatenate([grid, grid[:3]])  # repeated points pad short clouds: count once
    assert nearest_neighbour_spacing([padded]) == pytest.approx(0.5)
    assert nearest_neighbour_spacing([grid[:1], grid[:1]]) is None
    stats = compute_stats(TaskStore(tiny_data / "deforming_block" / "tiny" / "train.h5"))
    store = TaskStore(tiny_data / "deforming_block" / "tiny" / "train.h5")
    raw = nearest_neighbour_spacing([store.traj(i, 0)["pc_pos"][0] for i in range(store.n_tasks)])
    # normalised units, the same order as a spacing taken on a few clouds
    assert 0.5 < stats.point_spacing * stats.pos_scale / raw < 2.0
    assert Stats.from_dict({**stats.to_dict(), "point_spacing": None}).point_spacing is None
