"""Test process: ``tmkit replay ARGS...``."""

import sys

from tmkit_cli import main

if __name__ == "__main__":
    sys.argv = ["tmkit", "replay", *sys.argv[1:]]
    main()
