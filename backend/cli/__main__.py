"""``python -m backend.cli``: the ``seamteach`` command."""

from backend.cli import main

main()
