"""``python -m uuv_sim ...`` is ``uuv-sim ...``."""

import sys

from uuv_sim.cli import sim_main

if __name__ == "__main__":
    sys.exit(sim_main())
