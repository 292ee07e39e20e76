"""peach-train end to end on the tiny preset of the real generator and models."""

import json
import shutil

import h5py
import numpy as np
import pytest
import torch
import yaml
from conftest import run_cli

from peach.data.dataset import EpisodeDataset, TaskStore, collate, eval_episodes
from peach.data.normalize import Stats, compute_stats
from peach.interfaces import ModelSpec
from peach.latent_spread import latent_spread
from peach.training.module import NonFiniteLossError, PeachModule

TINY = ["preset=tiny", "trainer.progress=false"]


def _train(data, run_dir, *extra, check=True):
    return run_cli(
        "peach-train",
        *TINY,
        f"data_dir={data}",
        f"hydra.run.dir={run_dir}",
        "logger=csv",
        *extra,
        check=check,
    )


def _tiny_module(store: TaskStore, stats: Stats, encoder: str) -> PeachModule:
    """A width-8, one-block MaNGO module with ``encoder`` on the tiny data's shapes."""
    rec = store.traj(0, 0)
    spec = ModelSpec(
        dim=2,
        n_params=1,
        n_frames=rec["mesh_pos"].shape[0],
        n_observed=rec["pc_pos"].shape[0],
        n_points=rec["pc_pos"].shape[1],
        latent_dim=8,
    )
    return PeachModule(
        model_cfg={
            "encoder": {"name": encoder},
            "aggregator": {"name": "mean"},
            "simulator": {"name": "mango", "hparams": {"width": 8, "n_blocks": 1}},
        },
        spec=spec.__dict__,
        stats=stats.to_dict(),
        optim={"lr": 1e-3, "weight_decay": 0.0, "max_steps": 1},
    )


@pytest.fixture(scope="module")
def tiny_run(tiny_data, tmp_path_factory):
    run_dir = tmp_path_factory.mktemp("run")
    _train(tiny_data, run_dir, "seed=3")
    return run_dir


def test_run_writes_the_contract(tiny_run):
    m = json.loads((tiny_run / "metrics.json").read_text())
    for key in (
        "scene",
        "method",
        "encoder",
        "aggregator",
        "simulator",
        "aux",
        "seed",
        "preset",
        "n_params",
        "train",
        "test",
        "speed",
    ):
        assert key in m
    assert (m["scene"], m["method"], m["encoder"], m["simulator"], m["aux"], m["seed"]) == (
        "deforming_block",
        "peach",
        "peach",
        "mango",
        "both",
        3,
    )
    assert set(m["n_params"]) == {"encoder", "simulator", "aux", "total"}
    assert m["n_params"]["total"] == sum(m["n_params"][k] for k in ("encoder", "simulator", "aux"))
    assert m["train"]["steps"] == 4 and m["train"]["wall_s"] > 0
    assert set(m["test"]["rollout_mse"]) == {"1", "2"}
    assert all(v > 0 for v in m["test"]["rollout_mse"].values())
    assert len(m["test"]["rollout_mse_per_step"]) == 11  # tiny: 12 frames, frame 0 is given
    assert m["test"]["param_mse"] is not None
    p2m = m["test"]["point_to_mesh"]  # the ray-cast clouds lie on the true surface
    assert p2m["mean"] > 0 and p2m["truth"] < 1e-3 * p2m["mean"]
    assert len(p2m["per_frame"]) == len(p2m["frames"]) == 6  # tiny: 6 observed frames
    assert p2m["frames"] == sorted(p2m["frames"]) and p2m["frames"][0] == 0
    assert p2m["per_frame"][0] < 1e-3 * p2m["mean"]  # frame 0 is the given initial state
    assert set(m["speed"]["encode_ms"]) == {"1", "2"} and m["speed"]["device"] == "cpu"
    st = m["stability"]
    assert 0.0 <= st["diverged_fraction"] <= 1.0 and st["context_size"] == 2
    assert st["noise"]["0.0"] == st["dropout"]["0.0"]  # the clean rollout, measured once
    assert st["noise"]["0.05"] != st["noise"]["0.0"]  # the encoder sees the perturbed clouds
    assert "encoder:" in (tiny_run / "config.yaml").read_text()
    z = np.load(tiny_run / "latents.npz")  # one aggregated latent per test task
    assert z["latents"].shape[0] == z["params"].shape[0] == 2 and list(z["param_names"]) == [
        "poisson_ratio"
    ]
    spread = m["test"]["latent_spread"]  # computed from the latents just written
    assert spread == pytest.approx(latent_spread(z["latents"]))
    assert 0 < spread["relative"] and spread["std"] > 0
    assert list((tiny_run / "csv").glob("**/metrics.csv"))
    ckpt = torch.load(tiny_run / "checkpoints" / "best.ckpt", weights_only=True)
    assert "state_dict" in ckpt and "hyper_parameters" in ckpt


def test_qualitative_sample_is_the_model_rollout(tiny_data, tiny_run):
    """qualitative.npz: task 0's first test target at C = 2, in world units, and ``pred`` is
    what the trained model's simulator rolls out for it."""
    z = dict(np.load(tiny_run / "qualitative.npz", allow_pickle=False))
    store = TaskStore(tiny_data / "deforming_block" / "tiny" / "test.h5")
    (ep,) = eval_episodes(store, 2, 2, 1)[:1]
    rec, ctx = store.traj(0, ep.target), [store.traj(0, j) for j in ep.context]
    T, N, D = rec["mesh_pos"].shape
    assert (int(z["task"]), int(z["target"])) == (0, ep.target) == (0, 2)
    assert z["truth"].shape == z["pred"].shape == (T, N, D)
    np.testing.assert_array_equal(z["truth"], rec["mesh_pos"])
    np.testing.assert_array_equal(z["cells"], rec["cells"])
    np.testing.assert_array_equal(z["node_type"], rec["node_type"])
    K, P = ctx[0]["pc_type"].shape
    # the first context trajectory's clouds only (the panel draws one), and C itself
    assert z["context_pc"].shape == (1, K, P, D) and z["context_pc_type"].shape == (1, K, P)
    np.testing.assert_array_equal(z["context_pc"][0], ctx[0]["pc_pos"])
    np.testing.assert_array_equal(z["context_pc_type"][0], ctx[0]["pc_type"])
    assert int(z["n_context"]) == 2
    np.testing.assert_array_equal(z["context_frames"], ctx[0]["pc_frames"])
    assert str(z["consumes"]) == "points"

    ckpt = torch.load(tiny_run / "checkpoints" / "best.ckpt", weights_only=True)
    model = PeachModule(**ckpt["hyper_parameters"])
    model.load_state_dict(ckpt["state_dict"])
    model.eval()
    stats = Stats.from_dict(ckpt["hyper_parameters"]["stats"])
    cfg = yaml.safe_load((tiny_run / "config.yaml").read_text())
    ds = EpisodeDataset(store, stats, float(cfg["scene"]["collider_radius"]))
    batch = collate([ds[ep]])
    with torch.no_grad():
        pred = model.simulator.rollout(batch.target, model.encode(batch)[1])[0].numpy()
    world = pred * stats.pos_scale + np.asarray(stats.pos_mean)
    np.testing.assert_allclose(z["pred"], world, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(z["pos_mean"], stats.pos_mean)
    assert float(z["pos_scale"]) == pytest.approx(stats.pos_scale)
    # frame 0 is the given initial state; later frames are the model's, not the truth
    np.testing.assert_allclose(z["pred"][0], z["truth"][0], atol=1e-5)
    assert not np.allclose(z["pred"][-1], z["truth"][-1])


def test_same_seed_same_metrics(tiny_data, tiny_run, tmp_path):
    _train(tiny_data, tmp_path, "seed=3")
    a = json.loads((tiny_run / "metrics.json").read_text())["test"]
    b = json.loads((tmp_path / "metrics.json").read_text())["test"]
    assert a == b


def test_resume_from_checkpoint(tiny_data, tiny_run, tmp_path):
    shutil.copytree(tiny_run / "checkpoints", tmp_path / "checkpoints")
    _train(
        tiny_data,
        tmp_path,
        "seed=3",
        "trainer.max_steps=6",
        f"ckpt_path={tmp_path / 'checkpoints' / 'last.ckpt'}",
    )
    assert json.loads((tmp_path / "metrics.json").read_text())["train"]["steps"] == 6


def test_sweep_runs_every_job_with_wandb_offline(tiny_data, tmp_path):
    p = run_cli(
        "peach-train",
        "-m",
        *TINY,
        f"data_dir={tiny_data}",
        "aux=none,param",
        "seed=0,1",
        f"hydra.sweep.dir={tmp_path}",
    )
    metrics = sorted(tmp_path.glob("*/metrics.json"))
    assert len(metrics) == 4, p.stdout[-2000:]
    combos = {
        (json.loads(m.read_text())["aux"], json.loads(m.read_text())["seed"]) for m in metrics
    }
    assert combos == {("none", 0), ("none", 1), ("param", 0), ("param", 1)}
    for m in metrics:  # each job has its config, checkpoint and an offline wandb run
        d = m.parent
        assert (d / "config.yaml").exists() and (d / "checkpoints" / "best.ckpt").exists()
        assert list((d / "wandb").glob("offline-run-*"))


def test_no_context_method(tiny_data, tmp_path):
    _train(tiny_data, tmp_path, "method=no_context")
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["encoder"] == "none" and m["n_params"]["encoder"] == 0
    assert m["test"]["param_mse"] is None
    z = np.load(tmp_path / "qualitative.npz", allow_pickle=False)  # no latent, still a sample
    assert str(z["consumes"]) == "none" and z["pred"].shape == z["truth"].shape
    assert z["context_pc"].shape[0] == 1 and int(z["n_context"]) == 2  # one cloud kept, C = 2
    assert np.isfinite(z["context_pc"]).all()
    assert not (tmp_path / "latents.npz").exists() and "latent_spread" not in m["test"]


@pytest.mark.parametrize(
    "method", ["oracle", "mango", "oracle_mgn", "no_context_mgn", "gnn", "pstnet"]
)
def test_baseline_methods_train(tiny_data, tmp_path, method):
    _train(tiny_data, tmp_path, f"method={method}")
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["method"] == method and m["test"]["rollout_mse"]["2"] > 0


@pytest.mark.parametrize(
    "args,expect",
    [
        (["encoder=nope"], "peach"),
        (["method=no_context", "aux=param"], "needs a latent"),
        (["trainer.context_max=4"], "only 4"),
        (["trainer.ema_decay=1.5"], "trainer.ema_decay=1.5: expected a finite number in (0, 1)"),
        (["aux.weight=-1"], "aux.weight=-1"),
    ],
)
def test_bad_config_is_refused(tiny_data, tmp_path, args, expect):
    p = _train(tiny_data, tmp_path, *args, check=False)
    assert p.returncode != 0
    assert expect in p.stdout + p.stderr
    assert not (tmp_path / "metrics.json").exists()


def test_dataset_of_another_scene_is_refused(tiny_data, tmp_path):
    d = tmp_path / "data"
    shutil.copytree(tiny_data, d)
    with h5py.File(d / "deforming_block" / "tiny" / "train.h5", "a") as f:
        f.attrs["scene"] = "bending_beam"
    p = _train(d, tmp_path / "run", check=False)
    assert p.returncode != 0
    assert "bending_beam" in p.stderr and "deforming_block" in p.stderr


def test_nan_loss_names_step_and_tasks(tiny_data):
    store = TaskStore(tiny_data / "deforming_block" / "tiny" / "train.h5")
    stats = compute_stats(store)
    ds = EpisodeDataset(store, stats)
    model = _tiny_module(store, stats, "none")
    batch = collate([ds[e] for e in eval_episodes(store, 1, 1, 1)[:2]])
    batch.target.mesh_pos[:, 3] = float("nan")
    with pytest.raises(NonFiniteLossError, match=r"step 0, batch of task ids \[0, 1\]"):
        model.training_step(batch, 0)


def test_missing_data_is_built(tmp_path):
    data = tmp_path / "fresh"
    _train(data, tmp_path / "run", "method=no_context")
    assert (data / "deforming_block" / "tiny" / "train.h5").exists()
    assert (tmp_path / "run" / "metrics.json").exists()


def test_ood_split_trains_in_the_middle_and_tests_on_the_tails(tmp_path):

    from peach_plugins.scenes.deforming_block import OOD_CUTS

    data = tmp_path / "ood"
    _train(data, tmp_path / "run", "preset=tiny_ood", "method=no_context")
    d = data / "deforming_block" / "tiny_ood"
    assert sorted(p.name for p in d.glob("*.h5")) == ["test_ood.h5", "train.h5", "val.h5"]
    lo, hi = OOD_CUTS
    for split in ("train", "val", "test_ood"):
        with h5py.File(d / f"{split}.h5", "r") as f:
            nu = np.array([f[t].attrs["params"][0] for t in f])
        inside = (nu >= lo) & (nu <= hi)
        assert inside.all() if split != "test_ood" else not inside.any()
    m = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert m["test_split"] == "test_ood" and set(m["test"]["rollout_mse"]) == {"1", "2"}


def test_several_targets_per_task_share_one_context(tiny_data):
    """targets_per_task: distinct trajectories, latent routed to its task's targets."""
    from peach.data.dataset import Episode, EpisodeSampler
    from peach.errors import DataError

    store = TaskStore(tiny_data / "deforming_block" / "tiny" / "train.h5")
    n = store.n_traj(0)
    with pytest.raises(DataError, match="targets_per_task"):
        EpisodeSampler(store, 2, 1, n - 1, seed=0, targets_per_task=2)
    for batch in EpisodeSampler(store, 2, 1, n - 2, seed=0, targets_per_task=2):
        for ep in batch:
            used = [*ep.context, ep.target, *ep.extra_targets]
            assert len(ep.extra_targets) == 1 and len(set(used)) == len(used)

    stats = compute_stats(store)
    ds = EpisodeDataset(store, stats, with_sdf=False)
    torch.manual_seed(0)
    model = _tiny_module(store, stats, "oracle")
    shared = collate([ds[Episode(0, (0,), 1, (2,))], ds[Episode(1, (0,), 3, (1,))]])
    assert shared.target_task.tolist() == [0, 0, 1, 1]
    assert shared.target.mesh_pos.shape[0] == 4 and shared.task_id.tolist() == [0, 1]
    split = collate([ds[Episode(t, (0,), j)] for t, j in [(0, 1), (0, 2), (1, 3), (1, 1)]])
    assert split.target_task is None
    torch.testing.assert_close(model.losses(shared)["sim"], model.losses(split)["sim"])
    torch.testing.assert_close(model(shared), model(split))


def test_optimiser_is_fused_adamw_with_the_schedule(tiny_data):
    store = TaskStore(tiny_data / "deforming_block" / "tiny" / "train.h5")
    model = _tiny_module(store, compute_stats(store), "peach")
    model.optim = {"lr": 2e-3, "weight_decay": 1e-4, "max_steps": 10, "lr_schedule": "cosine"}
    conf = model.configure_optimizers()
    opt, sched = conf["optimizer"], conf["lr_scheduler"]["scheduler"]
    assert isinstance(opt, torch.optim.AdamW) and opt.defaults["fused"]
    assert opt.defaults["lr"] == 2e-3 and opt.defaults["weight_decay"] == 1e-4
    assert sum(len(g["params"]) for g in opt.param_groups) == len(list(model.parameters()))
    for _ in range(10):
        opt.step()
        sched.step()
    assert opt.param_groups[0]["lr"] == pytest.approx(0.05 * 2e-3)  # cosine down to 5 %


def test_latent_spread_tells_a_constant_latent_from_a_varied_one():
    rng = np.random.default_rng(0)
    varied = latent_spread(rng.normal(size=(8, 16)))
    assert 0.8 < varied["relative"] <= 1.0
    collapsed = latent_spread(np.full((8, 16), 3e-4) + 1e-9 * rng.normal(size=(8, 16)))
    assert collapsed["relative"] < 1e-4 and collapsed["rms"] == pytest.approx(3e-4, rel=1e-3)
    assert latent_spread(np.zeros((3, 4)))["relative"] == 0.0
    assert latent_spread(np.ones((1, 4)))["std"] == 0.0  # one task: nothing to compare
