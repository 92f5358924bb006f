"""Exceptions raised by the pure cores; their messages are meant for a test engineer."""

from __future__ import annotations

import math


class RthtError(Exception):
    """Base class of every error raised by the RtHT cores."""


class ConfigError(RthtError, ValueError):
    """A configuration value is invalid; the message says which and why."""


class NonFiniteError(RthtError, ValueError):
    """A NaN or infinite sample reached a core that refuses it."""


class TestAborted(RthtError):
    """The hybrid test must stop (for example a rig interlock); message = reason."""

    __test__ = False  # not a pytest test class


def require_finite(name: str, value: float) -> float:
    """Return ``value`` or raise :class:`NonFiniteError` naming the signal."""
    if not math.isfinite(value):
        raise NonFiniteError(f'{name} is not finite ({value!r})')
    return value


def yaml_error_text(error: Exception) -> str:
    """A PyYAML error as ``line L, column C: what is wrong (context)`` -- PyYAML calls the text it
    parsed ``<unicode string>``; the caller names the file."""
    mark = getattr(error, 'problem_mark', None)
    problem = getattr(error, 'problem', None) or ' '.join(str(error).split())
    context = getattr(error, 'context', None)
    where = f'line {mark.line + 1}, column {mark.column + 1}: ' if mark is not None else ''
    return f'{where}{problem}' + (f' ({context})' if context else '')
