"""``python -m uuv_controller --ros-args --params-file FILE`` starts the controller node."""

import sys

from uuv_controller.node import main

sys.exit(main())
