"""Exceptions raised by loom_avoid_ros.

Every error the package raises on bad input derives from :class:`LoomAvoidError` and from
:class:`ValueError`, so callers can catch either.
"""

__all__ = ['LoomAvoidError', 'ParameterError', 'ScenarioError', 'BagError']


class LoomAvoidError(ValueError):
    """Base class of every error raised by loom_avoid_ros on bad input."""


class ParameterError(LoomAvoidError):
    """A parameter value is not physical or a parameter file is malformed.

    Attributes:
        field: Name of the offending parameter (empty when not one field).
        reason: The message without the field name.
    """

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f'{field}: {message}' if field else message)
        self.field = field
        self.reason = message


class ScenarioError(LoomAvoidError):
    """A scenario file is missing, unreadable or malformed.

    The message names the file, the key (dotted path) and what was expected.
    """

    def __init__(self, source: str, key: str, message: str) -> None:
        where = f'{source}: {key}' if key else source
        super().__init__(f'{where}: {message}')
        self.source = source
        self.key = key


class BagError(LoomAvoidError):
    """A bag is missing, not a rosbag2 bag, truncated, or lacks a needed topic."""
