"""``peach-data scene=<name> preset=<tiny|small|paper> data_dir=<dir> [seed=0] [jobs=2]``."""

from __future__ import annotations

import json
import sys

import hydra
from omegaconf import DictConfig

import peach.cli._threads  # noqa: F401  (must run before numpy is imported)
from peach.errors import PeachError
from peach.paths import conf_dir
from peach.registry import SCENES


def verify(cfg: DictConfig) -> dict:
    """Check every split of the configured dataset; the first fault raises ``DataError``."""
    from peach.data.format import split_path
    from peach.data.verify import verify_file
    from peach.errors import DataError

    scene, preset = str(cfg.scene.name), str(cfg.preset.data)
    splits = list(SCENES.get(scene)().preset(preset).tasks)
    report = {}
    for split in splits:
        path = split_path(cfg.data_dir, scene, preset, split)
        if not path.exists():
            raise DataError(f"{path} does not exist (generate it: drop verify=true)")
        report[split] = {"file": str(path), **verify_file(path, scene=scene, preset=preset)}
    return {"verified": report}


def run(cfg: DictConfig) -> dict:
    from omegaconf import OmegaConf

    from peach.data.generate import generate
    from peach.settings import check_data, parse_shard

    check_data(OmegaConf.to_container(cfg, resolve=True))
    if cfg.get("verify", False):
        return verify(cfg)
    return generate(
        shard=parse_shard(cfg.get("shard")),
        assemble_only=bool(cfg.get("assemble", False)),
        scene_name=str(cfg.scene.name),
        preset_name=str(cfg.preset.data),
        data_dir=str(cfg.data_dir),
        seed=int(cfg.seed),
        jobs=int(cfg.jobs),
        progress=bool(cfg.progress),
    )


@hydra.main(config_path=str(conf_dir()), config_name="data", version_base="1.3")
def _main(cfg: DictConfig) -> None:
    try:
        summary = run(cfg)
    except PeachError as exc:
        print(f"peach-data: error: {exc}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print(
            "\npeach-data: interrupted; finished trajectories are kept, rerun the same "
            "command to resume",
            file=sys.stderr,
        )
        sys.exit(130)
    print(json.dumps(summary, indent=2))


def main() -> None:
    from hydra.core.config_store import ConfigStore

    # a third-party scene that ships no YAML is still selectable as scene=<name>
    for name in SCENES.names():
        if not (conf_dir() / "scene" / f"{name}.yaml").exists():
            ConfigStore.instance().store(
                group="scene", name=name, node={"name": name}, provider="peach-plugins"
            )
    _main()


if __name__ == "__main__":
    main()
