"""``python -m shadowpose.cli``: the ``shadowpose`` command (torchrun starts it so)."""

import sys

from . import main

if __name__ == "__main__":
    sys.exit(main())
