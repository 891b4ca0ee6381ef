"""The version of mrff (one place, imported by the package, the CLI and the report)."""

__version__ = "0.1.0"
