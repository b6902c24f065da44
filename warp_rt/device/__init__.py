"""Device side: @wp.struct tables, @wp.func helpers, and the Scene -> device builder.

Nothing here imports pxr; kernels know nothing of USD.
"""

import warp as _wp

_wp.config.quiet = True  # no banner or per-module compile lines on the user's terminal
