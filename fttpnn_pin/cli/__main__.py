"""``python -m fttpnn_pin.cli``: the ``fttpnn-pin`` command."""

from .main import command

command()
