"""One memoisation decorator for results that live as long as an object (a Scene, usually).

``functools.cache`` would keep every Scene alive for ever; ``per_object`` keys a
``weakref.WeakKeyDictionary`` on the first argument, so a result goes when its object does.
"""

from __future__ import annotations

import functools
import weakref
from collections.abc import Callable, Hashable
from typing import TypeVar

T = TypeVar("T")


def per_object(fn: Callable[[object, Hashable], T]) -> Callable[[object, Hashable], T]:
    """Memoise ``fn(obj, key)`` once per (``obj``, ``key``), held weakly by ``obj`` (which must be hashable and
    weak-referenceable, as a Scene is).

    The wrapper's ``cache`` attribute is the ``WeakKeyDictionary`` obj -> {key: result}; code that has to
    seed or inspect the cache (the live scene, the tests) reads and writes it.
    """
    cache: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    @functools.wraps(fn)
    def cached(obj, key):
        per_obj = cache.setdefault(obj, {})
        if key not in per_obj:
            per_obj[key] = fn(obj, key)
        return per_obj[key]

    cached.cache = cache
    return cached
