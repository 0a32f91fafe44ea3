"""``python -m uuv_observer --ros-args --params-file FILE`` starts the observer node."""

import sys

from uuv_observer.node import main

sys.exit(main())
