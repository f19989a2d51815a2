"""hytrack: the command line and the launcher of the processes (docs/architecture.md)."""

from base.version import __version__

__all__ = ["__version__"]
