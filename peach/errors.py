"""Exceptions with messages meant for the user (the CLIs print them without a traceback)."""


class PeachError(Exception):
    """Base class of errors caused by bad input, configuration or data."""


class PluginError(PeachError):
    """A plugin name is unknown, registered twice, or its package fails to import."""


class DataError(PeachError):
    """A dataset file or data directory is missing, foreign or of another format."""


class ConfigError(PeachError):
    """A configuration value is invalid."""
