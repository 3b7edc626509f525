"""The package version, in a module of its own: a release changes this file only, and no
episode (rows are identified by the episode code's fingerprint, which skips this file)."""

__version__ = "0.2.0"
