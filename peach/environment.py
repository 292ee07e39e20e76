"""What a dataset was generated and a run was trained with: Python, platform, CPU, packages.

Seeds fix the data only within one software and hardware environment: a different numpy,
scipy or embree build, or another CPU's vector kernels, can change the last bits of a
finite-element solve or a ray cast and so the content digest of a split. Recording the
environment beside the digest lets two builds that differ be explained.
"""

from __future__ import annotations

import os
import platform
from importlib import metadata

# Packages whose arithmetic reaches the data or the model: solvers, ray casting, training.
PACKAGES = ("numpy", "scipy", "torch", "h5py", "trimesh", "embreex", "scikit-fem", "lightning")


def cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux, else what ``platform`` reports)."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def environment() -> dict:
    """``{"python", "platform", "cpu", "cpus", "packages": {name: version or None}}``."""
    versions = {}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = None
    return {
        "python": platform.python_version(),
        "platform": platform.platform(),
        "cpu": cpu_model(),
        "cpus": os.cpu_count(),
        "packages": versions,
    }
