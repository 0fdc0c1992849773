"""Test process: ``tmkit replay ARGS...``."""

import sys

from tmkit_executor.cli import main

if __name__ == "__main__":
    sys.argv = ["tmkit", "replay", *sys.argv[1:]]
    main()
