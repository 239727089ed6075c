"""``python -m mrdesign.cli``: the same as the ``mrdesign`` command."""

from mrdesign.cli import run

run()
