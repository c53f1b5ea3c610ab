"""``python -m heli_bringup ...`` is the ``heli`` command."""

import sys

from .cli import main

sys.exit(main())
