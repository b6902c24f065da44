"""``python -m warp_rt.cli``: the ``warp-rt`` command."""

from .commands import run

run()
