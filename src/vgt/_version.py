"""The package's version, in the core layer: ``vgt.__version__`` and the CLI and viewer read it."""

__version__ = "0.1.0"
