"""User-facing errors. The CLI prints their message on one line and exits non-zero."""

from __future__ import annotations


class HytrackError(Exception):
    """Base class of the errors a user can cause and fix."""


class ConfigError(HytrackError):
    """A configuration value is missing, of the wrong type or out of its allowed range.

    The message names the parameter (as written in the TOML file, e.g. ``tracker.delta``) and
    the allowed range.
    """

    def __init__(self, parameter: str, message: str) -> None:
        self.parameter = parameter
        super().__init__(f"{parameter}: {message}")
