"""Fig. 3b: dispersion of the fluctuating and the compressed states; inset c_L against E_SW.

Shares ``fig3.toml`` and the run files with the other Fig. 3 protocols; the study and its
outputs are described in :mod:`openmm_granular.figure3`.  Usage::

    python protocols/fig3b.py [--quick] [--config FILE] [--out runs/fig3]
"""

import sys
from pathlib import Path

from openmm_granular import figure3

HERE = Path(__file__).resolve().parent


def main(argv=None):
    """Run the protocol (see the module docstring)."""
    return figure3.main("fig3b", __doc__, HERE / "fig3.toml", argv)


if __name__ == "__main__":
    sys.exit(main())
