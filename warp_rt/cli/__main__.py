"""``python -m warp_rt.cli``: the ``warp-rt`` command."""

import sys

from .main import main

sys.exit(main())
