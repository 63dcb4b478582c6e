"""The package version, below every layer (results record it)."""

__version__ = "0.1.0"
