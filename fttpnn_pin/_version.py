"""The package version, in one place (read by pyproject.toml and written into every run's meta)."""

__version__ = "0.1.0"
