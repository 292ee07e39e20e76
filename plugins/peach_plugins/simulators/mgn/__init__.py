"""MeshGraphNets: the step-based graph network simulator baseline (one frame -> the next)."""

from peach_plugins.simulators.mgn.simulator import MgnSimulator

__all__ = ["MgnSimulator"]
