"""peach: in-context learned physics simulators conditioned on point-cloud context."""

__version__ = "0.1.0"
