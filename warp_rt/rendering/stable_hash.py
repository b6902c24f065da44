"""Kernel-cache hashes that do not depend on what a process compiled before.

Warp (1.20.1) hashes a ``@wp.func`` by its source, its argument types, what it references and its
``wp.static`` expressions.  A ``wp.static`` inside an unrolled loop (``for i in range(wp.static(n)):
wp.static(funcs[i])(...)``, the light dispatch's chains) cannot be evaluated when the function is
declared: Warp evaluates it during code generation and records the result in the function's
``adj.deferred_static_expressions``, which the hash includes from then on.  So the same function
hashes one way in a process that has not generated code for it yet and another way once any module
using it has been compiled or loaded: a kernel built after that (its name, from its hash, and its
module's cache key) differs from the same kernel built first in a fresh process, and a warm kernel
cache misses (the test suite's workers recompiled 17 modules for this; ``warp-rt warmup`` of a stage
with lights warmed a kernel that the next render did not find).

``resolve_deferred_statics`` runs that code generation once, when the function is made, so its hash
includes the evaluated expressions in every process from the start.
"""

from __future__ import annotations

import warp as wp


def resolve_deferred_statics(*funcs) -> None:
    """Evaluate the loop-dependent ``wp.static`` expressions of ``funcs`` now (host; Warp functions).

    Functions without such expressions are left alone.  The build is Warp's own (``Function.build``
    without a module builder, as Warp does for a callee), under Warp's code-generation lock; it fills
    ``adj.deferred_static_expressions``, which every later build rewrites with the same entries.
    A Warp without these internals leaves the functions as they are (the hash then behaves as
    Warp's does).
    """
    try:
        from warp._src.codegen import _codegen_lock
    except ImportError:  # another Warp layout
        return
    for func in funcs:
        adj = getattr(func, "adj", None)
        if adj is None or not getattr(adj, "has_unresolved_static_expressions", False):
            continue
        options = func.module.resolve_options(wp.config) if hasattr(func.module, "resolve_options") else {}
        with _codegen_lock:
            func.build(None, options | {"output_arch": None})
