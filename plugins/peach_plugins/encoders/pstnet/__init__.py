"""PSTNet point spatio-temporal convolution baseline encoder (entry point ``pstnet``)."""

from peach_plugins.encoders.pstnet.encoder import PstnetEncoder

__all__ = ["PstnetEncoder"]
