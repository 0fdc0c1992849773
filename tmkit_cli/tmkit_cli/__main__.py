"""``python -m tmkit_cli``: the tmkit command."""

from . import main

main()
