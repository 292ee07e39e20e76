"""peach: in-context learned physics simulators conditioned on point-cloud context."""

__version__ = "0.1.0"

from peach.resolvers import register as _register_resolvers  # noqa: E402

_register_resolvers()


def load(checkpoint, config=None, compile=False):
    """A trained model for inference (``peach.inference.load``)."""
    from peach.inference import load as _load

    return _load(checkpoint, config, compile=compile)
