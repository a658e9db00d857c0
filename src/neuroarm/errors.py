"""Exceptions raised by neuroarm.

Every error that reaches a user names what was wrong, the offending value and, where one
exists, the fix.  The command line prints ``str(error)`` on one line and exits with status 2.
"""


class NeuroarmError(Exception):
    """Base class of every error neuroarm raises on purpose."""


class ConfigError(NeuroarmError, ValueError):
    """A configuration value, file or argument is invalid."""


class KinematicsError(NeuroarmError, ValueError):
    """A target is unreachable or a configuration is (near) singular."""


class DesignError(NeuroarmError, ValueError):
    """A controller design request violates the conditions of its theorem."""
