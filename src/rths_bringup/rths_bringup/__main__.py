"""``python -m rths_bringup``: the rths command."""

from rths_bringup.cli import main

main()
