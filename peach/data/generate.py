"""Dataset generation: parallel, deterministic for a seed, resumable, never half-written.

Every trajectory is one unit of work, saved by the worker that made it to
``<data_dir>/<scene>/<preset>/.staging/<split>/task_XXXXX/traj_YY.npz`` (temporary name, then
rename).  When a split's units are all there, they are streamed into ``<split>.h5.tmp`` which
is renamed to ``<split>.h5``.  An interrupted run therefore loses at most the trajectories in
flight, and rerunning the same command resumes.  Seeds are derived per task and trajectory
from (seed, split, task, trajectory), so the data do not depend on ``jobs``.
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import shutil
import signal
import time
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import dataclass
from multiprocessing import get_context
from pathlib import Path

import h5py
import numpy as np

import peach
from peach.data.format import (
    FORMAT_VERSION,
    SPLITS,
    check_file,
    check_trajectory,
    root_attrs,
    split_path,
    task_name,
    traj_name,
)
from peach.errors import DataError
from peach.interfaces.scene import Scene, ScenePreset
from peach.registry import SCENES

MARKER = ".peach-data"
_SPLIT_CODE = {s: k for k, s in enumerate(SPLITS)}


def task_rng(seed: int, split: str, task: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, _SPLIT_CODE[split], task, 0]))


def traj_rng(seed: int, split: str, task: int, traj: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, _SPLIT_CODE[split], task, 1 + traj]))


def build_scene(name: str) -> Scene:
    return SCENES.get(name)()


def task_params(scene: Scene, preset: ScenePreset, seed: int, split: str, task: int) -> np.ndarray:
    return np.asarray(scene.sample_params(task_rng(seed, split, task), split, preset), np.float64)


@dataclass(frozen=True)
class _Unit:
    split: str
    task: int
    traj: int


_WORKER_SCENES: dict[str, Scene] = {}


def _exit_with_parent() -> None:
    """Ask Linux to send SIGTERM when the parent dies (a SIGKILL of ``peach-data`` alone)."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):  # not Linux: workers end when their pipe closes
        pass
    if os.getppid() == 1:  # the parent died before the request took effect
        os._exit(1)


def _worker_init() -> None:
    # The parent handles Ctrl-C; workers finish the trajectory in hand so nothing is torn.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _exit_with_parent()


def disk_full(exc: BaseException) -> bool:
    return isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT)


def _no_space(path: Path, need: int | None = None) -> DataError:
    more = f" (needs about {need / 2**20:.0f} MiB)" if need else ""
    return DataError(
        f"no space left on the device for {path}{more}; nothing was written under a final "
        "name: free space and rerun the same command to resume"
    )


def _run_unit(scene_name: str, preset_name: str, seed: int, unit: _Unit, out: str) -> float:
    t0 = time.perf_counter()
    scene = _WORKER_SCENES.get(scene_name) or _WORKER_SCENES.setdefault(
        scene_name, build_scene(scene_name)
    )
    preset = scene.preset(preset_name)
    params = task_params(scene, preset, seed, unit.split, unit.task)
    record = scene.generate_trajectory(
        params, traj_rng(seed, unit.split, unit.task, unit.traj), preset
    )
    where = f"{scene_name}/{unit.split}/{task_name(unit.task)}/{traj_name(unit.traj)}"
    check_trajectory(record, scene.dim, where)
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.stem + ".tmp.npz")
    try:
        np.savez(tmp, **record)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        if disk_full(exc):
            raise _no_space(path) from None
        raise
    return time.perf_counter() - t0


def prepare_data_dir(data_dir: Path) -> None:
    """Create ``data_dir`` or accept an empty or peach-made one; refuse anything else."""
    if data_dir.exists() and not data_dir.is_dir():
        raise DataError(f"data_dir {data_dir} exists and is not a directory")
    if data_dir.is_dir() and any(data_dir.iterdir()) and not (data_dir / MARKER).exists():
        raise DataError(
            f"data_dir {data_dir} is not empty and was not made by peach (no {MARKER} file); "
            "choose a new or empty directory"
        )
    try:
        data_dir.mkdir(parents=True, exist_ok=True)
        (data_dir / MARKER).touch()
    except OSError as exc:
        raise DataError(f"data_dir {data_dir} is not writable: {exc}") from exc
    if not os.access(data_dir, os.W_OK):
        raise DataError(f"data_dir {data_dir} is not writable")


def _check_manifest(staging: Path, manifest: dict) -> None:
    path = staging / "manifest.json"
    if path.exists():
        old = json.loads(path.read_text())
        if old != manifest:
            diff = {k: (old.get(k), v) for k, v in manifest.items() if old.get(k) != v}
            raise DataError(
                f"{staging} holds an unfinished run with other settings {diff} (old, new); "
                f"rerun with the old settings or delete {staging}"
            )
    else:
        staging.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(manifest, indent=1))


def _assemble(
    scene: Scene,
    preset_name: str,
    preset: ScenePreset,
    seed: int,
    split: str,
    staging: Path,
    final: Path,
) -> None:
    """Stream one split's trajectories from the staging area into its HDF5 file.

    HDF5 can crash the process on a full disk instead of raising, so the space the staged
    trajectories take (an upper bound of the compressed file) is checked before writing.
    """
    tmp = final.with_name(final.name + ".tmp")
    need = sum(p.stat().st_size for p in staging.rglob("*.npz")) + (1 << 20)
    if shutil.disk_usage(final.parent).free < need:
        raise _no_space(final, need)
    try:
        _write_split(scene, preset_name, preset, seed, split, staging, tmp)
    except BaseException as exc:
        tmp.unlink(missing_ok=True)
        if disk_full(exc):
            raise _no_space(final, need) from None
        raise
    os.replace(tmp, final)


def _write_split(
    scene: Scene,
    preset_name: str,
    preset: ScenePreset,
    seed: int,
    split: str,
    staging: Path,
    tmp: Path,
) -> None:
    with h5py.File(tmp, "w") as f:
        f.attrs.update(
            root_attrs(
                scene.name,
                scene.dim,
                scene.dt,
                scene.param_names,
                seed,
                f"peach-{peach.__version__}/{scene.name}-{scene.version}",
                preset_name,
                preset.tasks[split],
                preset.trajectories_per_task,
            )
        )
        for i in range(preset.tasks[split]):
            g = f.create_group(task_name(i))
            g.attrs["params"] = task_params(scene, preset, seed, split, i)
            for j in range(preset.trajectories_per_task):
                with np.load(staging / task_name(i) / f"{traj_name(j)}.npz") as rec:
                    tg = g.create_group(traj_name(j))
                    for key in rec.files:
                        # fletcher32: a flipped byte fails the read (peach.data.verify)
                        tg.create_dataset(key, data=rec[key], compression="lzf", fletcher32=True)


def generate(
    scene_name: str,
    preset_name: str,
    data_dir: str | Path,
    seed: int = 0,
    jobs: int = 2,
    progress: bool = True,
    log: Callable[[str], None] = print,
    shard: tuple[int, int] | None = None,
    assemble_only: bool = False,
) -> dict:
    """Generate every split of one scene at one preset; returns a summary dict.

    ``shard=(i, n)`` makes only the trajectories whose index (over splits, tasks and
    trajectories, in that order) is ``i`` modulo ``n``: n such jobs may run at once, on
    machines sharing ``data_dir``; whichever finds every trajectory of a split staged
    assembles it. ``assemble_only`` assembles what is complete and generates nothing.
    """
    scene = build_scene(scene_name)
    preset = scene.preset(preset_name)
    if jobs < 1:
        raise DataError(f"jobs must be >= 1, got {jobs}")
    if shard is not None and not 0 <= shard[0] < shard[1]:
        raise DataError(f"shard={shard[0]}/{shard[1]}: expected I/N with 0 <= I < N")
    data_dir = Path(data_dir)
    prepare_data_dir(data_dir)
    out_dir = data_dir / scene_name / preset_name
    out_dir.mkdir(parents=True, exist_ok=True)
    staging = out_dir / ".staging"
    job = _Job(scene, preset, scene_name, preset_name, data_dir, staging, seed)
    t0 = time.perf_counter()
    unit_seconds: list[float] = []
    # concurrent jobs of a sweep that all find the data missing: one builds, the others wait;
    # shards hold the lock only to check the staging area and to assemble
    with _locked(out_dir):
        todo = job.pending_splits()
        if shard is None and not assemble_only:
            job.run(todo, None, jobs, progress, log, unit_seconds)
            job.assemble(todo)
            return summarize(
                data_dir, scene_name, preset_name, time.perf_counter() - t0, unit_seconds
            )
    if not assemble_only:
        job.run(todo, shard, jobs, progress, log, unit_seconds)
    with _locked(out_dir):
        todo = job.pending_splits()
        missing = job.missing(todo)
        job.assemble([s for s in todo if not missing.get(s)])
    waiting = {s: n for s, n in missing.items() if n}
    if assemble_only and waiting:
        raise DataError(
            f"{out_dir}: cannot assemble yet, trajectories still missing per split {waiting}; "
            "run the missing shards (or peach-data without shard=) first"
        )
    if waiting:
        return {
            "scene": scene_name,
            "preset": preset_name,
            "shard": f"{shard[0]}/{shard[1]}" if shard else None,
            "generated": len(unit_seconds),
            "waiting_for": waiting,
        }
    summary = summarize(data_dir, scene_name, preset_name, time.perf_counter() - t0, unit_seconds)
    return summary | ({"shard": f"{shard[0]}/{shard[1]}"} if shard else {})


class _locked:
    """An exclusive ``flock`` on ``<out_dir>/.lock`` for the duration of a ``with`` block."""

    def __init__(self, out_dir: Path) -> None:
        self.path = out_dir / ".lock"

    def __enter__(self) -> None:
        self.f = open(self.path, "w")
        fcntl.flock(self.f, fcntl.LOCK_EX)

    def __exit__(self, *exc) -> None:
        self.f.close()  # closing releases the lock


@dataclass
class _Job:
    scene: Scene
    preset: ScenePreset
    scene_name: str
    preset_name: str
    data_dir: Path
    staging: Path
    seed: int

    def final(self, split: str) -> Path:
        return split_path(self.data_dir, self.scene_name, self.preset_name, split)

    def staged(self, u: _Unit) -> Path:
        return self.staging / u.split / task_name(u.task) / f"{traj_name(u.traj)}.npz"

    def pending_splits(self) -> list[str]:
        """Splits without a final file (an existing one must match the seed and preset)."""
        todo = []
        for split in self.preset.tasks:
            final = self.final(split)
            if final.exists():
                attrs = check_file(
                    final, scene=self.scene_name, dim=self.scene.dim, preset=self.preset_name
                )
                if int(attrs["seed"]) != self.seed:
                    raise DataError(
                        f"{final} was generated with seed {int(attrs['seed'])}, this run asks for "
                        f"seed {self.seed}; use another data_dir or delete the file"
                    )
                continue
            todo.append(split)
        if todo:
            _check_manifest(
                self.staging,
                {
                    "scene": self.scene_name,
                    "preset": self.preset_name,
                    "seed": self.seed,
                    "scene_version": self.scene.version,
                    "format_version": FORMAT_VERSION,
                },
            )
        return todo

    def units(self, splits: list[str]) -> list[_Unit]:
        """Every trajectory of ``splits`` in the fixed order that shards partition."""
        return [
            _Unit(split, i, j)
            for split in self.preset.tasks
            if split in splits
            for i in range(self.preset.tasks[split])
            for j in range(self.preset.trajectories_per_task)
        ]

    def missing(self, splits: list[str]) -> dict[str, int]:
        out = {s: 0 for s in splits}
        for u in self.units(splits):
            out[u.split] += not self.staged(u).exists()
        return out

    def run(self, splits, shard, jobs, progress, log, unit_seconds) -> None:
        units = self.units(splits)
        if shard is not None:
            units = [u for k, u in enumerate(units) if k % shard[1] == shard[0]]
        todo = [u for u in units if not self.staged(u).exists()]
        done = len(units) - len(todo)
        if not todo:
            return
        if done:
            log(f"resuming: {done}/{len(units)} trajectories already generated")
        _run_all(
            self.scene_name,
            self.preset_name,
            self.seed,
            todo,
            self.staging,
            jobs,
            progress,
            done,
            len(units),
            unit_seconds,
        )

    def assemble(self, splits: list[str]) -> None:
        for split in splits:
            _assemble(
                self.scene,
                self.preset_name,
                self.preset,
                self.seed,
                split,
                self.staging / split,
                self.final(split),
            )
            shutil.rmtree(self.staging / split)
        if self.staging.exists() and not any(p.is_dir() for p in self.staging.iterdir()):
            shutil.rmtree(self.staging)


_BLAS_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextmanager
def _one_blas_thread_in_children() -> Iterator[None]:
    """Spawned workers inherit the environment: pin their BLAS to one thread unless the user
    chose otherwise. Each worker runs one trajectory at a time, and BLAS threads beyond the
    cores spin against each other (a tiny build inside a busy ``peach-train`` took 10x
    longer)."""
    unset = [v for v in _BLAS_VARS if v not in os.environ]
    os.environ.update(dict.fromkeys(unset, "1"))
    try:
        yield
    finally:
        for v in unset:
            os.environ.pop(v, None)


def _run_all(
    scene_name: str,
    preset_name: str,
    seed: int,
    units: list[_Unit],
    staging: Path,
    jobs: int,
    progress: bool,
    done: int,
    total: int,
    unit_seconds: list[float],
) -> None:
    """Run ``units`` inline (jobs=1) or in a spawn pool; append each unit's seconds."""
    from tqdm import tqdm

    bar = tqdm(
        total=total,
        initial=done,
        unit="traj",
        desc=f"{scene_name}",
        disable=not progress,
        mininterval=1.0,
        dynamic_ncols=True,
    )
    out = {
        u: str(staging / u.split / task_name(u.task) / f"{traj_name(u.traj)}.npz") for u in units
    }
    try:
        if jobs == 1:
            for u in units:
                unit_seconds.append(_run_unit(scene_name, preset_name, seed, u, out[u]))
                bar.update()
            return
        with (
            _one_blas_thread_in_children(),
            ProcessPoolExecutor(
                jobs, mp_context=get_context("spawn"), initializer=_worker_init
            ) as pool,
        ):
            pending = {
                pool.submit(_run_unit, scene_name, preset_name, seed, u, out[u]) for u in units
            }
            try:
                while pending:
                    finished, pending = wait(pending, return_when=FIRST_COMPLETED)
                    for fut in finished:
                        unit_seconds.append(fut.result())
                        bar.update()
            except OSError as exc:
                for fut in pending:
                    fut.cancel()
                if disk_full(exc):
                    raise _no_space(staging) from None
                raise
            except BaseException:
                for fut in pending:
                    fut.cancel()
                raise
    finally:
        bar.close()


def summarize(
    data_dir: str | Path,
    scene_name: str,
    preset_name: str,
    wall_s: float = 0.0,
    unit_seconds: list[float] | None = None,
) -> dict:
    """Counts, shapes and parameter ranges of each split file, for printing."""
    summary: dict = {
        "scene": scene_name,
        "preset": preset_name,
        "wall_s": round(wall_s, 2),
        "splits": {},
    }
    if unit_seconds:
        summary["seconds_per_trajectory"] = round(float(np.mean(unit_seconds)), 3)
    for split in SPLITS:
        path = split_path(data_dir, scene_name, preset_name, split)
        if not path.exists():
            continue
        with h5py.File(path, "r") as f:
            tasks = sorted(k for k in f if k.startswith("task_"))
            params = np.stack([f[t].attrs["params"] for t in tasks])
            g0 = f[tasks[0]]
            tr0 = g0[sorted(g0)[0]]
            summary["splits"][split] = {
                "file": str(path),
                "tasks": len(tasks),
                "trajectories_per_task": len(g0),
                "frames": tr0["mesh_pos"].shape[0],
                "nodes": tr0["mesh_pos"].shape[1],
                "points": tr0["pc_pos"].shape[1],
                "observed_frames": tr0["pc_pos"].shape[0],
                "param_min": dict(
                    zip(
                        f.attrs["param_names"].astype(str),
                        params.min(0).round(4).tolist(),
                        strict=True,
                    )
                ),
                "param_max": dict(
                    zip(
                        f.attrs["param_names"].astype(str),
                        params.max(0).round(4).tolist(),
                        strict=True,
                    )
                ),
                "size_mb": round(path.stat().st_size / 2**20, 2),
            }
    return summary
