"""GNN baseline encoder: per-frame PointNet patch tokens on a spatio-temporal KNN graph
(entry point ``gnn``)."""

from peach_plugins.encoders.gnn_encoder.encoder import GnnEncoder
from peach_plugins.encoders.gnn_encoder.graph import build_space_time_edges, knn_excluding_self

__all__ = ["GnnEncoder", "build_space_time_edges", "knn_excluding_self"]
