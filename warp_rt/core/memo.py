"""One memoisation decorator for results that live as long as an object (a Scene, usually).

``functools.cache`` would keep every Scene alive for ever; ``per_object`` keys a
``weakref.WeakKeyDictionary`` on the first argument, so a result goes when its object does.
"""

from __future__ import annotations

import functools
import weakref
from collections.abc import Callable, Hashable


def per_object(fn: Callable | None = None, *, key: Callable[[object], Hashable] | None = None):
    """Memoise ``fn(obj, arg)`` once per (``obj``, ``key(arg)``) (``key`` None: ``arg`` itself), held weakly
    by ``obj`` (which must be hashable and weak-referenceable, as a Scene is).

    Use as ``@per_object`` or ``@per_object(key=...)``. The wrapper's ``cache`` attribute is the
    ``WeakKeyDictionary`` obj -> {key: result}; code that has to seed or inspect the cache (the live scene,
    the tests) reads and writes it.
    """
    if fn is None:
        return functools.partial(per_object, key=key)
    cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    @functools.wraps(fn)
    def cached(obj, arg):
        per_obj = cache.setdefault(obj, {})
        k = arg if key is None else key(arg)
        if k not in per_obj:
            per_obj[k] = fn(obj, arg)
        return per_obj[k]

    cached.cache = cache
    return cached
