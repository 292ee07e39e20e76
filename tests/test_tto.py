"""Test-time optimisation on a tiny trained Oracle (real generator, real model)."""

import pytest
import torch
from conftest import run_cli

import peach
from peach.data.dataset import EpisodeDataset, TaskStore
from peach.training.test_time_optimisation import ContextFit, evaluate_tto, fit_latent


@pytest.fixture(scope="module")
def oracle(tiny_data, tmp_path_factory):
    run = tmp_path_factory.mktemp("oracle")
    run_cli(
        "peach-train", "preset=tiny", "method=oracle", "aux=none", f"data_dir={tiny_data}",
        f"hydra.run.dir={run}", "trainer.progress=false", "logger=csv",
        "trainer.stability=false", "trainer.max_steps=10",
    )  # fmt: skip
    m = peach.load(run / "checkpoints" / "last.ckpt")
    store = TaskStore(tiny_data / "deforming_block" / "tiny" / "test.h5")
    return m.module, EpisodeDataset(store, m.stats, m.collider_radius, with_sdf=False)


def test_fit_recovers_the_latent_that_made_the_observations(oracle):
    """Clouds sampled from the surfaces the frozen simulator makes at z* = 0.6: fitting from
    z = 0 finds z* again."""
    torch.manual_seed(0)
    model, ds = oracle
    fit = ContextFit(ds, 0, (0, 1), frames=6)
    z_true = torch.full((1, model.simulator.latent_dim), 0.6)
    with torch.no_grad():
        pred = model.simulator.rollout(fit.batch.target, z_true.expand(2, -1))
    for b in range(2):
        N = fit.weights[b].shape[1]
        fit.clouds[b] = torch.einsum("sn,knd->ksd", fit.weights[b], pred[b, fit.frames[b], :N])
        fit.valid[b] = torch.ones(fit.clouds[b].shape[:2])
    z0 = torch.zeros_like(z_true)
    z, curve = fit_latent(model, fit, z0, iters=60, lr=0.05)
    assert curve[-1] < 0.05 * curve[0]
    assert (z - z_true).abs().max() < 0.1 < (z0 - z_true).abs().max()
    assert all(p.requires_grad for p in model.simulator.parameters())  # restored afterwards


def test_evaluation_fits_every_task_and_never_ends_worse(oracle):
    model, ds = oracle
    r = evaluate_tto(model, ds, n_context=2, iters=5)
    assert r["tasks"] == ds.store.n_tasks and r["targets"] > 0
    assert r["chamfer_after"] <= r["chamfer_before"]  # the best latent seen is kept
    assert r["rollout_mse"] > 0 and r["fit_seconds_per_task"] > 0
    assert r["param_mse"] is not None  # the Oracle's latent is the parameters


def test_unknown_initialisation_is_refused(oracle):
    model, ds = oracle
    with pytest.raises(ValueError, match="init must be"):
        evaluate_tto(model, ds, n_context=2, iters=1, init="random")
