"""Checkpoints that are safe to load and never half-written.

Every checkpoint the trainer reads goes through ``verify_checkpoint`` (a local file, a zip
whose CRCs match, loadable with ``weights_only=True``); every one it writes goes to a
temporary name first and is renamed when complete, so a kill or a full disk leaves the
previous ``last.ckpt`` in place.
"""

from __future__ import annotations

import errno
import os
import time
import zipfile
from pathlib import Path
from typing import Any

import torch
from lightning.fabric.plugins.io.torch_io import TorchCheckpointIO
from lightning.pytorch.callbacks import Callback

from peach.errors import ConfigError, DataError

LAST = "last.ckpt"


class CheckpointError(DataError):
    """A checkpoint is missing, remote, truncated, corrupt or not loadable safely."""


def is_remote(path: str | os.PathLike) -> bool:
    return "://" in str(path)


def verify_checkpoint(path: str | os.PathLike, option: str = "ckpt_path") -> Path:
    """Check that ``path`` is a complete, uncorrupted local torch checkpoint.

    torch does not check the zip's CRCs when it loads, so a flipped byte inside a weight would
    load silently; ``testzip`` reads every member and compares them.
    """
    if is_remote(path):
        raise CheckpointError(
            f"{option}={path}: remote checkpoints are not loaded (Lightning would unpickle them "
            "without weights_only); download the file and pass its local path"
        )
    p = Path(path)
    if not p.is_file():
        raise CheckpointError(f"{option}={p}: no such checkpoint file")
    if p.stat().st_size == 0:
        raise CheckpointError(f"{option}={p}: the file is empty")
    try:
        with zipfile.ZipFile(p) as zf:
            bad = zf.testzip()
    except (zipfile.BadZipFile, OSError, EOFError) as exc:
        raise CheckpointError(
            f"{option}={p}: not a complete torch checkpoint (truncated or another format: {exc})"
        ) from None
    if bad is not None:
        raise CheckpointError(f"{option}={p}: corrupt (CRC mismatch in member {bad!r})")
    return p


def load_checkpoint(path: str | os.PathLike, option: str = "ckpt_path") -> dict[str, Any]:
    """``torch.load`` of a verified checkpoint with ``weights_only=True``."""
    p = verify_checkpoint(path, option)
    try:
        return torch.load(p, map_location="cpu", weights_only=True)
    except Exception as exc:  # the unpickler refuses anything but tensors and plain data
        raise CheckpointError(f"{option}={p}: cannot be loaded safely ({exc})") from None


def checkpoint_step(path: str | os.PathLike) -> int:
    """The optimiser step a checkpoint was written at."""
    return int(load_checkpoint(path)["global_step"])


def _disk_full(exc: OSError) -> bool:
    return exc.errno in (errno.ENOSPC, errno.EDQUOT)


class AtomicCheckpointIO(TorchCheckpointIO):
    """Writes to ``<name>.tmp`` then renames; reads only verified files, ``weights_only``."""

    def save_checkpoint(self, checkpoint: dict, path, storage_options=None) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        try:
            torch.save(checkpoint, tmp)
            with open(tmp, "rb") as f:
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            if _disk_full(exc):
                raise ConfigError(
                    f"no space left on the device while writing checkpoint {path}; the previous "
                    "checkpoint is kept: free space and rerun the same command to resume"
                ) from None
            raise
        except BaseException:
            tmp.unlink(missing_ok=True)
            raise

    def load_checkpoint(self, path, map_location=None, weights_only=None) -> dict:
        return load_checkpoint(path)


class PeriodicCheckpoint(Callback):
    """Writes ``last.ckpt`` every ``every`` optimiser steps and after the last one, so a killed
    run resumes from at most ``every`` steps back and a finished run's ``last.ckpt`` holds its
    final step.

    It also keeps the run's training wall time across resumes (``train_seconds``, saved in
    the checkpoint's callback state): the time of every segment up to its last checkpoint."""

    def __init__(self, dirpath: str | os.PathLike, every: int) -> None:
        if every < 1:
            raise ConfigError(f"trainer.checkpoint_every must be >= 1, got {every}")
        self.path, self.every = Path(dirpath) / LAST, int(every)
        self._before = 0.0  # seconds of earlier segments, restored from the checkpoint
        self._start: float | None = None
        self._end: float | None = None  # set when fit ends, so later reads do not grow

    def train_seconds(self) -> float:
        """Training wall time so far, this segment included (up to the end of fit once it
        has ended: loading the best checkpoint and testing are not training time)."""
        if self._start is None:
            return self._before
        end = time.perf_counter() if self._end is None else self._end
        return self._before + end - self._start

    def state_dict(self) -> dict:
        return {"train_seconds": self.train_seconds()}

    def load_state_dict(self, state_dict: dict) -> None:
        self._before = float(state_dict.get("train_seconds", 0.0))

    def on_train_start(self, trainer, pl_module) -> None:
        self._start, self._end = time.perf_counter(), None

    def on_train_end(self, trainer, pl_module) -> None:
        self._end = time.perf_counter()

    def on_train_batch_end(self, trainer, pl_module, outputs, batch, batch_idx) -> None:
        step = trainer.global_step
        if step % self.every == 0 or step >= trainer.max_steps:
            trainer.save_checkpoint(self.path, weights_only=False)  # the full state, to resume
