"""The package version (one place: the package, its result files and exports read it)."""

__version__ = "0.1.0"
