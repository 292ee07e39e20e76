"""MaNGO: trajectory-level graph network simulator (one static graph, [B, T, N, F] features)."""

from peach_plugins.simulators.mango.simulator import MangoSimulator

__all__ = ["MangoSimulator"]
