"""``python -m fttpnn_pin``: the ``fttpnn-pin`` command."""

from .cli.main import command

command()
