"""``python -m openmm_granular.paper NAME [--quick] [--config FILE] [--out DIR]``."""

import sys

from . import registry

if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] in ("-h", "--help"):
        print(f"usage: python -m openmm_granular.paper NAME [--quick] [--config FILE] "
              f"[--out DIR]\nprotocols: {', '.join(registry.names())}")
        sys.exit(0 if len(sys.argv) >= 2 else 2)
    sys.exit(registry.run(sys.argv[1], sys.argv[2:]))
