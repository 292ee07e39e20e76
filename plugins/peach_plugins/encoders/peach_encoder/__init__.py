"""PEACH's spatio-temporal point-patch encoder (entry point ``peach``)."""

from peach_plugins.encoders.peach_encoder.encoder import PeachEncoder

__all__ = ["PeachEncoder"]
