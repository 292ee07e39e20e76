"""Contracts every registered scene keeps, whoever wrote it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from peach.errors import ConfigError
from peach.registry import SCENES


@pytest.fixture(params=SCENES.names())
def scene(request):
    return SCENES.get(request.param)()


def test_presets_use_only_declared_options(scene):
    for name, preset in scene.presets.items():
        assert set(preset.options) <= set(scene.option_names), (scene.name, name)
        assert scene.checked_options(preset) == dict(preset.options)


def test_unknown_option_is_refused_by_name(scene):
    bad = replace(scene.preset("tiny"), options={"no_such_option": 1})
    with pytest.raises(ConfigError, match="no_such_option"):
        scene.checked_options(bad)


def test_parameters_lie_in_their_ranges(scene):
    rng = np.random.default_rng(0)
    assert set(scene.log_params) <= set(scene.param_names)
    for split in scene.preset("tiny").tasks:
        p = scene.sample_params(rng, split, scene.preset("tiny"))
        assert p.shape == (len(scene.param_names),)
        for v, n in zip(p, scene.param_names, strict=True):
            lo, hi = scene.param_ranges[n]
            assert lo <= v <= hi, (n, v)
