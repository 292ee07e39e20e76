"""Weight EMA: the update rule, and what a run with trainer.ema_decay writes and resumes."""

import json
import shutil

import pytest
import torch
from test_train import _train

from peach.errors import ConfigError
from peach.training.ema import ema_update_fn


def test_ema_update_averages_floats_and_copies_integers():
    avg = [torch.zeros(3), torch.tensor(5)]
    cur = [torch.ones(3), torch.tensor(9)]
    update = ema_update_fn(0.75)
    update(avg, cur, torch.tensor(1))
    assert torch.allclose(avg[0], torch.full((3,), 0.25))
    update(avg, cur, torch.tensor(2))
    assert torch.allclose(avg[0], torch.full((3,), 0.4375))  # 0.75 * 0.25 + 0.25
    assert avg[1].item() == 9


@pytest.mark.parametrize("decay", [0.0, 1.0, -0.1, 2.0])
def test_ema_decay_outside_the_open_unit_interval_is_refused(decay):
    with pytest.raises(ConfigError, match="trainer.ema_decay"):
        ema_update_fn(decay)


def test_run_with_ema_checkpoints_the_average_and_resumes(tiny_data, tmp_path):
    run = tmp_path / "run"
    _train(tiny_data, run, "seed=3", "trainer.ema_decay=0.5")
    last = torch.load(run / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=True)
    avg, raw = last["state_dict"], last["current_model_state"]
    assert avg.keys() == raw.keys()
    floats = [k for k, v in avg.items() if v.is_floating_point()]
    # the tiny run takes 4 steps: an average of 0.5 lags behind the raw weights
    assert any(not torch.equal(avg[k], raw[k]) for k in floats)
    assert int(last["averaging_state"]["n_averaged"]) == last["global_step"] == 4
    best = torch.load(run / "checkpoints" / "best.ckpt", map_location="cpu", weights_only=True)
    assert "current_model_state" in best and "averaging_state" in best

    resumed = tmp_path / "resumed"  # a fresh run dir: the finished one would be skipped
    shutil.copytree(run / "checkpoints", resumed / "checkpoints")
    p = _train(
        tiny_data,
        resumed,
        "seed=3",
        "trainer.ema_decay=0.5",
        "trainer.max_steps=6",
        f"ckpt_path={resumed / 'checkpoints' / 'last.ckpt'}",
    )
    assert "Found current_model_state" in p.stdout + p.stderr  # both states restored
    assert json.loads((resumed / "metrics.json").read_text())["train"]["steps"] == 6
