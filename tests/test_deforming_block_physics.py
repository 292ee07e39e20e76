"""End-to-end checks of the Deforming Block physics (quasi-static indentation)."""

from __future__ import annotations

import numpy as np
import pytest

from peach_plugins.scenes.deforming_block.physics import INDENTATION, simulate_block

SEED = 7


@pytest.fixture(scope="module", params=[-0.7, 0.4], ids=["nu=-0.7", "nu=0.4"])
def run(request):
    nu = request.param
    return nu, simulate_block(nu, np.random.default_rng(SEED))


def test_output_layout(run):
    _, out = run
    T, nb = 52, out["block_nodes"]
    assert nb == 81
    pos, cells, node_type = out["mesh_pos"], out["cells"], out["node_type"]
    assert pos.dtype == np.float32 and pos.shape[0] == T and pos.shape[2] == 2
    n = pos.shape[1]
    assert cells.dtype == np.int32 and cells.min() == 0 and cells.max() == n - 1
    assert np.all(cells[:128] < nb) and np.all(cells[128:] >= nb)
    assert node_type.dtype == np.int8 and node_type.shape == (n,)
    assert np.all(node_type[nb:] == 2) and np.count_nonzero(node_type[:nb] == 1) == 9
    assert out["block_boundary"].shape == (32, 2) and out["block_boundary"].max() < nb
    assert out["collider_boundary"].min() >= nb
    center, radius = out["collider_center"], out["collider_radius"]
    assert center.shape == (T, 2) and 0.1 <= radius <= 0.4
    # collider ring moves rigidly with the centre; bottom edge stays clamped
    ring = pos[:, out["collider_boundary"][:, 0]].astype(np.float64)
    assert np.allclose(np.linalg.norm(ring - center[:, None], axis=2), radius, atol=1e-6)
    clamped = node_type == 1
    assert np.array_equal(pos[:, clamped], np.broadcast_to(pos[0, clamped], pos[:, clamped].shape))
    # straight down at constant speed, from touching to INDENTATION x height
    assert np.allclose(np.diff(center[:, 0]), 0) and np.allclose(np.diff(center[:, 1], 2), 0)
    assert np.isclose(center[0, 1] - center[-1, 1], INDENTATION * 1.0)
    assert np.isclose(center[0, 1] - radius, pos[0, :nb, 1].max())


def test_energy_penetration_and_inversion(run):
    nu, out = run
    d = out["diagnostics"]
    assert d["stored_energy"] > 0
    assert abs(d["work"] - d["stored_energy"]) <= 1e-2 * d["stored_energy"], (nu, d)
    assert d["max_penetration_over_h"] < 1e-3, (nu, d)
    assert d["min_J"] > 0, (nu, d)
    # the block really deforms under the collider
    pos, nb = out["mesh_pos"], out["block_nodes"]
    top = pos[:, nb - 9 : nb, 1]
    assert np.allclose(top[0], 1.0) and top[-1].min() < 1.0 - 0.5 * INDENTATION


def test_same_seed_gives_identical_output(run):
    nu, out = run
    again = simulate_block(nu, np.random.default_rng(SEED))
    for key in ("mesh_pos", "cells", "node_type", "collider_center", "block_boundary"):
        assert np.array_equal(out[key], again[key]), key
    assert out["diagnostics"] == again["diagnostics"]
    other = simulate_block(nu, np.random.default_rng(SEED + 1), n_frames=6)
    assert other["mesh_pos"].shape[0] == 6
    assert not np.array_equal(other["mesh_pos"][0], out["mesh_pos"][0])
