"""MaNGO's mesh-context encoder on ground-truth context mesh trajectories (entry point
``mango_mesh``; privileged information)."""

from peach_plugins.encoders.mango_mesh_encoder.encoder import MangoMeshEncoder
from peach_plugins.encoders.mango_mesh_encoder.temporal_cnn import TemporalCNN

__all__ = ["MangoMeshEncoder", "TemporalCNN"]
