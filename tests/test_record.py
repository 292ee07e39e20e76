"""The shared generation helpers: retrying a failed draw and building the sensed record."""

from __future__ import annotations

import numpy as np
import pytest

from peach.data.retry import retry
from peach.sensing import Camera2D, observe_2d, sdf_targets_2d, sensed_record


def test_retry_draws_again_until_success_and_reraises_the_last_failure():
    calls = []

    def draw():
        calls.append(1)
        if len(calls) < 3:
            raise ArithmeticError(f"attempt {len(calls)}")
        return len(calls)

    assert retry(draw, ArithmeticError, 5) == 3
    calls.clear()
    with pytest.raises(ArithmeticError, match="attempt 2"):
        retry(draw, ArithmeticError, 2)
    with pytest.raises(ValueError, match="attempts"):
        retry(draw, ArithmeticError, 0)
    calls.clear()
    with pytest.raises(ArithmeticError):  # other errors are not swallowed
        retry(draw, KeyError, 5)
    assert len(calls) == 1


def _square_sim(with_load: bool) -> dict[str, np.ndarray]:
    x, y = np.meshgrid(np.linspace(-0.5, 0.5, 3), np.linspace(0.0, 1.0, 3))
    pos0 = np.stack([x.ravel(), y.ravel()], axis=1)
    pos = np.stack([pos0 * (1 + 0.05 * t) for t in range(4)])  # [T=4, N=9, 2]
    sim = {
        "mesh_pos": pos.astype(np.float32),
        "cells": np.array([[0, 1, 4], [0, 4, 3]]),
        "node_type": np.zeros(9, np.int64),
        "boundary": np.array([[0, 1], [1, 2], [2, 5], [5, 8], [8, 7], [7, 6], [6, 3], [3, 0]]),
    }
    if with_load:
        sim["node_load"] = np.zeros((4, 9, 2), np.float32)
    return sim


@pytest.mark.parametrize("with_load", [False, True])
def test_sensed_record_matches_the_sensing_steps_it_replaces(with_load):
    sim = _square_sim(with_load)
    cams = [Camera2D(position=(0.0, 3.0), look_at=(0.0, 0.5), fov_deg=60.0, n_rays=64)]
    box = (np.array([-1.0, -0.5]), np.array([1.0, 1.5]))
    rec = sensed_record(
        sim,
        [(sim["boundary"], 0)],
        cams,
        16,
        sim["boundary"],
        8,
        box,
        0.02,
        np.random.default_rng(0),
    )
    rng = np.random.default_rng(0)
    pos = sim["mesh_pos"].astype(np.float64)
    pc = observe_2d(pos, [(sim["boundary"], 0)], cams, 16, every=2, rng=rng)
    sdf = sdf_targets_2d(pos, sim["boundary"], pc[2], 8, box[0], box[1], 0.02, rng)
    for k, v in zip(
        ("pc_pos", "pc_type", "pc_frames", "sdf_query", "sdf_value"), (*pc, *sdf), strict=True
    ):
        np.testing.assert_array_equal(rec[k], v)
    assert ("node_load" in rec) == with_load
    assert "boundary" not in rec  # only the stored fields


def test_sensed_record_refuses_a_one_dimensional_mesh():
    sim = {"mesh_pos": np.zeros((3, 4, 1)), "cells": np.zeros((1, 2)), "node_type": np.zeros(4)}
    with pytest.raises(ValueError, match=r"mesh_pos.*\[T, N, 2\]"):
        sensed_record(
            sim,
            [],
            [],
            4,
            np.zeros((0, 2)),
            4,
            (np.zeros(1), np.ones(1)),
            0.1,
            np.random.default_rng(0),
        )
