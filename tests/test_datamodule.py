"""The run's LightningDataModule on the real tiny Deforming Block data."""

import pytest
import torch
from hydra import compose, initialize_config_dir

from peach.paths import conf_dir
from peach.training.datamodule import EpisodeDataModule


def _module(data, *overrides) -> EpisodeDataModule:
    with initialize_config_dir(str(conf_dir()), version_base="1.3"):
        cfg = compose("train", overrides=["preset=tiny", f"data_dir={data}", *overrides])
    return EpisodeDataModule(cfg)


def test_statistics_and_spec_come_from_the_training_split(tiny_data):
    dm = _module(tiny_data)
    assert dm.spec.dim == 2 and dm.spec.n_params == len(dm.param_names)
    assert dm.stats.disp_scale > 0 and dm.eval_splits[0] in ("test", "test_ood")


def test_loaders_need_the_datasets_first(tiny_data):
    with pytest.raises(RuntimeError, match="build_datasets"):
        _module(tiny_data).train_dataloader()


def test_a_resumed_module_continues_the_batch_sequence(tiny_data):
    """``start_step`` = k: the first batch is the uninterrupted run's batch k, across an
    epoch boundary too (the tiny train split is a few batches long)."""
    full = _module(tiny_data, "seed=5")
    full.build_datasets(with_sdf=False, with_mesh_context=False)
    loader = full.train_dataloader()
    ref = list(loader) + list(loader)  # two epochs, as Lightning iterates one loader
    k = len(loader) + 1
    resumed = _module(tiny_data, "seed=5")
    resumed.build_datasets(with_sdf=False, with_mesh_context=False)
    resumed.start_step = k
    got = next(iter(resumed.train_dataloader()))
    assert torch.equal(got.task_id, ref[k].task_id)
    assert torch.equal(got.target.mesh_pos, ref[k].target.mesh_pos)
    assert torch.equal(got.context.pc_pos, ref[k].context.pc_pos)
    assert not torch.equal(got.target.mesh_pos, ref[k - 1].target.mesh_pos)
