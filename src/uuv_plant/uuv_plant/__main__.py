"""``python -m uuv_plant --ros-args --params-file FILE`` starts the plant node."""

import sys

from uuv_plant.node import main

sys.exit(main())
