"""OmegaConf resolvers the configs use; registered when ``peach`` is imported, so that every
way of composing a config (the CLIs, ``hydra.compose`` in tests and tools) resolves alike."""

from __future__ import annotations

from omegaconf import DictConfig, OmegaConf


def merge_sizes(base: DictConfig, override: DictConfig | None) -> DictConfig:
    """The preset's size table with the scene's entries for that preset on top (a scene may
    add keys the preset lacks, such as ``simulator_time_patch``)."""
    out = OmegaConf.to_container(base, resolve=True)
    if override is not None:
        out.update(OmegaConf.to_container(override, resolve=True))
    return OmegaConf.create(out)


def register() -> None:
    from peach.training.identity import run_suffix

    for name, fn in (("peach_sizes", merge_sizes), ("peach_run_suffix", run_suffix)):
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, fn)
