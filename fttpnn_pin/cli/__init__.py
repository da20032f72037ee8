"""The ``fttpnn-pin`` command line: :func:`main` parses, one module per command runs it."""

from __future__ import annotations

from .main import main

__all__ = ["main"]
