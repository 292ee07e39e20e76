"""The run's data: every split's store, the normalisation statistics, episode datasets and
their loaders, as one ``LightningDataModule``."""

from __future__ import annotations

import logging
from pathlib import Path

import lightning as L
import torch
from omegaconf import DictConfig

from peach.data.dataset import EpisodeDataset, EpisodeSampler, TaskStore, collate, eval_episodes
from peach.data.format import SPLITS, split_path
from peach.data.normalize import Stats, compute_stats
from peach.errors import ConfigError, DataError
from peach.interfaces import ModelSpec
from peach.registry import SCENES

log = logging.getLogger("peach")


def ensure_data(cfg: DictConfig) -> dict[str, Path]:
    """Paths of every split of the configured dataset, generating it when any is missing."""
    scene, preset = str(cfg.scene.name), str(cfg.preset.data)
    if scene not in SCENES:  # an imported dataset (peach-import): its files are all there is
        paths = {s: split_path(cfg.data_dir, scene, preset, s) for s in SPLITS}
        paths = {s: p for s, p in paths.items() if p.exists()}
        if not paths:
            raise DataError(
                f"scene {scene!r} is not registered (registered: {', '.join(SCENES.names())}) "
                f"and {Path(cfg.data_dir) / scene / preset} holds no split files: import own "
                "simulations with peach-import (docs/own_data.md)"
            )
    else:
        splits = list(SCENES.get(scene)().preset(preset).tasks)
        paths = {s: split_path(cfg.data_dir, scene, preset, s) for s in splits}
    if not all(p.exists() for p in paths.values()):
        from peach.data.generate import generate

        log.info("building missing data: %s/%s in %s", scene, preset, cfg.data_dir)
        generate(
            scene,
            preset,
            cfg.data_dir,
            seed=int(cfg.get("data_seed", 0)),
            jobs=int(cfg.data_jobs),
            progress=bool(cfg.trainer.progress),
            log=log.info,
        )
    for need in ("train", "val"):
        if need not in paths:
            raise ConfigError(f"dataset preset {preset!r} of {scene!r} has no {need!r} split")
    if not {"test", "test_ood"} & set(paths):
        raise ConfigError(f"dataset preset {preset!r} of {scene!r} has no test split")
    return paths


def verify_splits(paths: dict[str, Path], scene: str, dim: int, preset: str) -> dict[str, dict]:
    """Read and check every split before training, so a corrupt test file is found now, not
    after hours of training; returns each split's :func:`peach.data.verify.verify_file`
    record (content digest ``sha256``, per-field ``field_sha256``, ``environment``)."""
    from peach.data.verify import verify_file

    records = {}
    for split, path in paths.items():
        info = verify_file(path, scene=scene, dim=dim, preset=preset)
        records[split] = info
        if not info["checksummed"]:
            log.warning(
                "%s has no checksums (written by an older peach-data): corruption "
                "inside it cannot be detected; regenerate it to add them",
                path,
            )
    return records


def _log_params(scene: str) -> tuple[str, ...]:
    """The scene's log-normalised parameters (none when the scene is not registered here)."""
    return tuple(getattr(SCENES.get(scene), "log_params", ())) if scene in SCENES else ()


def model_spec(cfg: DictConfig, store: TaskStore, stats: Stats) -> ModelSpec:
    rec = store.traj(0, 0)
    return ModelSpec(
        dim=int(store.attrs["dim"]),
        n_params=len(store.attrs["param_names"]),
        n_frames=rec["mesh_pos"].shape[0],
        n_observed=rec["pc_pos"].shape[0],
        n_points=rec["pc_pos"].shape[1],
        latent_dim=int(cfg.sizes.latent_dim),
        has_load="node_load" in rec,
        disp_scale=float(stats.disp_scale),
        point_spacing=stats.point_spacing,
    )


class EpisodeDataModule(L.LightningDataModule):
    """Opening it generates missing data, verifies every split and computes the training
    statistics (``stats``, ``spec``), which the model is built from; ``build_datasets`` then
    makes the episode datasets with what that model needs (SDF targets, context meshes).

    Training episodes come from a seeded ``EpisodeSampler``; a resumed run sets
    ``start_step`` so that its batches continue the killed run's sequence.
    """

    def __init__(self, cfg: DictConfig) -> None:
        super().__init__()
        self.cfg = cfg
        paths = ensure_data(cfg)
        scene, dim, preset = str(cfg.scene.name), int(cfg.scene.dim), str(cfg.preset.data)
        # the content digest of every split: metrics.json records it, and a resumed run
        # refuses data that changed under it
        self.data_records = verify_splits(paths, scene, dim, preset)
        self.data_digests = {s: v["sha256"] for s, v in self.data_records.items()}
        self.stores = {
            s: TaskStore(p, scene=scene, dim=dim, preset=preset) for s, p in paths.items()
        }
        self.stats = compute_stats(self.stores["train"], log_params=_log_params(scene))
        self.spec = model_spec(cfg, self.stores["train"], self.stats)
        self.n_ctx_max = max(cfg.trainer.test_context_sizes)
        self.eval_splits = [s for s in ("test", "test_ood") if s in self.stores]
        for s in ("val", *self.eval_splits):  # refuse impossible context sizes before training
            eval_episodes(self.stores[s], self.n_ctx_max, self.n_ctx_max, 1)
        self.datasets: dict[str, EpisodeDataset] = {}
        self.start_step = 0

    @property
    def param_names(self) -> list[str]:
        return list(self.stores["train"].attrs["param_names"])

    def build_datasets(self, with_sdf: bool, with_mesh_context: bool) -> None:
        radius = float(self.cfg.scene.collider_radius)
        self.datasets = {
            s: EpisodeDataset(
                st, self.stats, radius, with_sdf=with_sdf, with_mesh_context=with_mesh_context
            )
            for s, st in self.stores.items()
        }

    def _dataset(self, split: str) -> EpisodeDataset:
        if split not in self.datasets:
            raise RuntimeError("EpisodeDataModule.build_datasets must run before its loaders")
        return self.datasets[split]

    def train_dataloader(self) -> torch.utils.data.DataLoader:
        tr, cfg = self.cfg.trainer, self.cfg
        t = self.trainer  # set by Lightning when fitting; data-parallel ranks shard the batch
        rank, world = (t.global_rank, t.world_size) if t is not None else (0, 1)
        sampler = EpisodeSampler(
            self.stores["train"],
            int(tr.batch_size),
            int(tr.context_min),
            int(tr.context_max),
            int(cfg.seed),
            int(tr.get("targets_per_task", 1)),
            rank=rank,
            world_size=world,
        )
        # here, not in a hook: Lightning draws the first batch before any epoch hook runs
        sampler.start_at(self.start_step)
        return torch.utils.data.DataLoader(
            self._dataset("train"),
            batch_sampler=sampler,
            collate_fn=collate,
            num_workers=int(tr.num_workers),
        )

    def val_dataloader(self) -> torch.utils.data.DataLoader:
        # every process validates on all of it: the metric is then exact, not a mean of means
        tr = self.cfg.trainer
        eps = eval_episodes(self.stores["val"], self.n_ctx_max, self.n_ctx_max, tr.max_val_targets)
        bs = int(tr.batch_size)
        return torch.utils.data.DataLoader(
            self._dataset("val"),
            batch_sampler=[eps[k : k + bs] for k in range(0, len(eps), bs)],
            collate_fn=collate,
        )
