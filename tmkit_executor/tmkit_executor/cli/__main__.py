"""``python -m tmkit_executor.cli``: the tmkit command."""

from . import main

main()
