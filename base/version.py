"""hytrack's version: one constant for every package (the command line, the web view)."""

__version__ = "0.1.0"
"""The same as ``[project] version`` in pyproject.toml."""
