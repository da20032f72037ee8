"""``python -m fttpnn_pin.cli``: the ``fttpnn-pin`` command."""

import sys

from .main import main

sys.exit(main())
