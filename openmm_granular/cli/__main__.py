"""``python -m openmm_granular.cli ...``: the ``openmm-granular`` command."""

import sys

from . import main

if __name__ == "__main__":
    sys.exit(main())
