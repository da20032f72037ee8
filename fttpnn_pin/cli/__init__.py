"""The ``fttpnn-pin`` command line: :func:`main` parses, one module per command runs it."""

from __future__ import annotations

from .main import command, main

__all__ = ["command", "main"]
