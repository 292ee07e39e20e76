"""Experiment sweeps: every experiment composes, sweeps run in parallel with joblib, finished
jobs are skipped on a re-run, a crashed job does not stop the others, submitit_local works."""

import json

import pytest
from conftest import ROOT, run_cli
from hydra import compose, initialize_config_dir
from omegaconf import OmegaConf

from peach.paths import conf_dir

EXPERIMENTS = sorted(p.stem for p in (ROOT / "conf" / "experiment").glob("*.yaml"))
TINY = ["preset=tiny", "trainer.progress=false", "logger=csv", "hydra.sweeper.params.seed=0"]


@pytest.mark.parametrize("name", [e for e in EXPERIMENTS if e != "demo"])
def test_experiment_composes_with_valid_choices(name):
    with initialize_config_dir(str(conf_dir()), version_base="1.3"):
        cfg = compose("train", overrides=[f"experiment={name}"], return_hydra_config=True)
    params = cfg.hydra.sweeper.params
    assert "seed" in params and cfg.experiment_name == name
    for group in ("method", "aux", "augment", "preset", "scene", "model_size"):
        for choice in str(params.get(group, "")).split(","):
            if choice:
                assert (conf_dir() / group / f"{choice}.yaml").exists(), (group, choice)


def test_sweep_skips_finished_jobs_on_rerun(tiny_data, tmp_path):
    args = [
        "-m",
        "experiment=ablation_aux",
        *TINY,
        f"data_dir={tiny_data}",
        f"hydra.sweep.dir={tmp_path}",
    ]
    run_cli("peach-train", *args)
    done = sorted(tmp_path.glob("*/metrics.json"))
    assert len(done) == 4
    stamps = [p.stat().st_mtime_ns for p in done]
    p = run_cli("peach-train", *args)
    assert p.stdout.count("skipping") == 4
    assert [q.stat().st_mtime_ns for q in done] == stamps


def test_crashed_job_does_not_stop_the_sweep(tiny_data, tmp_path):
    p = run_cli(
        "peach-train",
        "-m",
        "experiment=ablation_aux",
        *TINY,
        f"data_dir={tiny_data}",
        "method=no_context",
        "aux=param,none",  # the command line wins over the config
        f"hydra.sweep.dir={tmp_path}",
        check=False,
    )
    assert p.returncode != 0
    (failed,) = [d for d in tmp_path.iterdir() if "aux=param" in d.name]
    (ok,) = [d for d in tmp_path.iterdir() if "aux=none" in d.name]
    assert "needs a latent" in (failed / "error.txt").read_text()
    assert json.loads((ok / "metrics.json").read_text())["aux"] == "none"


def test_submitit_local_launcher(tiny_data, tmp_path):
    run_cli(
        "peach-train",
        "-m",
        "preset=tiny",
        "trainer.progress=false",
        "logger=csv",
        "method=no_context",
        "seed=0",
        f"data_dir={tiny_data}",
        "hydra/launcher=submitit_local",
        f"hydra.sweep.dir={tmp_path}",
    )
    assert len(list(tmp_path.glob("*/metrics.json"))) == 1


@pytest.mark.parametrize(
    "scene,preset",
    [("deforming_block", "small"), ("deforming_block", "paper"), ("trampoline", "small")],
)
def test_time_patch_comes_from_the_scene_sizes(scene, preset):
    """A scene sets its simulator's time patch per preset; scenes that set none get 1."""
    import yaml

    own = yaml.safe_load((conf_dir() / "scene" / f"{scene}.yaml").read_text())["sizes"]
    patch = (own.get(preset) or {}).get("simulator_time_patch", 1)
    with initialize_config_dir(str(conf_dir()), version_base="1.3"):
        cfg = compose("train", overrides=[f"scene={scene}", f"preset={preset}"])
    assert cfg.simulator.hparams.time_patch == patch


@pytest.mark.parametrize(
    "scene", ["deforming_block", "sheet_deformation", "bending_beam", "trampoline"]
)
@pytest.mark.parametrize("preset", ["tiny", "small", "paper"])
def test_sizes_are_the_preset_table_with_the_scene_entries_on_top(scene, preset):
    import yaml

    base = yaml.safe_load((conf_dir() / "preset" / f"{preset}.yaml").read_text())["sizes"]
    own = yaml.safe_load((conf_dir() / "scene" / f"{scene}.yaml").read_text())["sizes"]
    with initialize_config_dir(str(conf_dir()), version_base="1.3"):
        cfg = compose("train", overrides=[f"scene={scene}", f"preset={preset}"])
    assert OmegaConf.to_container(cfg.sizes, resolve=True) == {**base, **(own.get(preset) or {})}


@pytest.mark.parametrize("scene", ["deforming_block", "sheet_deformation"])
def test_schedule_comes_from_the_size_table(scene):
    """The learning rate and the weight average are part of a scene's size (its recipe)."""
    with initialize_config_dir(str(conf_dir()), version_base="1.3"):
        cfg = compose("train", overrides=[f"scene={scene}", "preset=small"])
        override = compose("train", overrides=[f"scene={scene}", "preset=small", "trainer.lr=5e-4"])
    assert cfg.trainer.lr == cfg.sizes.lr and cfg.trainer.ema_decay == cfg.sizes.ema_decay
    assert override.trainer.lr == 5e-4  # the command line still wins


def test_paper_size_simulator_has_the_papers_parameter_count():
    """The paper's runtime table gives its Trampoline simulator 3.01M parameters: the public
    MaNGO code's blocks (width 128 x 15, temporal kernel 7, one Linear + activation per edge
    and node update); a hidden layer in those updates would give 3.50M."""
    from peach.interfaces import ModelSpec
    from peach_plugins.simulators.mango.simulator import MangoSimulator

    with initialize_config_dir(str(conf_dir()), version_base="1.3"):
        cfg = compose("train", overrides=["scene=trampoline", "preset=paper"])
    hp = OmegaConf.to_container(cfg.simulator.hparams, resolve=True)
    spec = ModelSpec(dim=3, n_params=2, n_frames=50, n_observed=25, n_points=512, latent_dim=128)
    sim = MangoSimulator(spec, cfg.sizes.latent_dim, **hp)
    assert hp["kernel_size"] == 7 and hp["mlp_layers"] == 1
    assert round(sum(p.numel() for p in sim.parameters()) / 1e6, 2) == 3.01
    hidden = MangoSimulator(spec, cfg.sizes.latent_dim, **{**hp, "mlp_layers": 2})
    assert round(sum(p.numel() for p in hidden.parameters()) / 1e6, 2) == 3.50


@pytest.mark.parametrize("experiment", ["main_results", "sizing", "ood"])
def test_experiments_take_a_launcher_from_the_command_line(experiment):
    """An experiment runs locally with joblib, and a launcher named on the command line
    (SLURM through submitit) replaces it whole instead of clashing with its settings."""
    p = run_cli(
        "peach-train", f"experiment={experiment}", "hydra/launcher=submitit_slurm", "--cfg", "hydra"
    )
    assert "SlurmLauncher" in p.stdout and "JoblibLauncher" not in p.stdout
    p = run_cli("peach-train", f"experiment={experiment}", "--cfg", "hydra")
    assert "JoblibLauncher" in p.stdout and "n_jobs: ${jobs}" in p.stdout
