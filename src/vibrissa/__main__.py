"""``python -m vibrissa``: the ``vibrissa`` command."""
import sys

from vibrissa.cli import main

if __name__ == "__main__":
    sys.exit(main())
