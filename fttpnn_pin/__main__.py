"""``python -m fttpnn_pin``: the ``fttpnn-pin`` command."""

import sys

from .cli.main import main

sys.exit(main())
