"""Device side: @wp.struct tables, @wp.func helpers, and the Scene -> device builder.

Nothing here imports pxr; kernels know nothing of USD.
"""
