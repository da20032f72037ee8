"""Where compiled code is cached: a user cache folder, never the package's install location.

numba's ``cache=True`` writes next to the source (``__pycache__`` inside site-packages) when
it can. A later ``pip install -e`` of the same package removes the package's files but not
those, which leaves an ``__init__``-less ``fttpnn_pin/`` folder in site-packages that shadows
the editable install as a namespace package. So the cache goes to
``$XDG_CACHE_HOME/fttpnn-pin/numba`` (``~/.cache/fttpnn-pin/numba``) unless the user has
chosen a place with ``NUMBA_CACHE_DIR``.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["cache_dir", "use_user_cache_for_numba"]


def cache_dir() -> Path:
    """The package's user cache folder (not created here)."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "fttpnn-pin"


def use_user_cache_for_numba() -> None:
    """Point numba's cache at :func:`cache_dir` unless ``NUMBA_CACHE_DIR`` is set already.

    numba reads the variable when it is first imported, so this runs before any module of
    the package imports numba.
    """
    os.environ.setdefault("NUMBA_CACHE_DIR", str(cache_dir() / "numba"))


use_user_cache_for_numba()  # on import: the package's __init__ imports this module first
