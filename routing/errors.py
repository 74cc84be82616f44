"""One exception family for every error a user can cause.

Every message names what was wrong (file:line:col, field or frame) and what was expected,
listing the valid choices when there is a finite set of them. The CLI prints these
messages without a traceback and exits with status 2.
"""

from __future__ import annotations

from collections.abc import Iterable


class RoutingError(Exception):
    """Base class of all user-facing errors of the framework."""


class ConfigError(RoutingError):
    """Bad configuration: a YAML tree, a scene, a parameter value."""


class ModelError(RoutingError):
    """Bad robot model or frame name."""


class IKError(RoutingError):
    """Bad IK objective (frame, weight shape, NaN target)."""


class TactileError(RoutingError):
    """Bad tactile input that cannot be reported as good_contact=false."""


class BackendError(RoutingError):
    """The backend cannot do what was asked (no hardware, no display, ...)."""


def choices(valid: Iterable[str]) -> str:
    """Format a list of valid names for an error message: "valid: a, b, c"."""
    names = sorted(str(v) for v in valid)
    return "valid: " + (", ".join(names) if names else "(none)")
