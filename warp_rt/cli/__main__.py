"""``python -m warp_rt.cli``: the ``warp-rt`` command."""

import sys

from .commands import main

sys.exit(main())
