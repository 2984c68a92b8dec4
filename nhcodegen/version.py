"""The version of nhcodegen (one place: the package, the CLI and the generated C headers read it)."""

__version__ = "0.1.0"
