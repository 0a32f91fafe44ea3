"""``python -m uuv_reference --ros-args --params-file FILE`` starts the reference node."""

import sys

from uuv_reference.node import main

sys.exit(main())
