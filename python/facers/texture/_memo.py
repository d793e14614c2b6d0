"""A small process-wide cache for what the texture stage derives from a topology or a texture
size alone (the atlas, the texel raster, the mesh graph): thread-safe and single-flight, so the
fit's background preparation (:func:`facers.fit.texture.prepare_texture`) and the texture
stage never compute the same value twice."""

from __future__ import annotations

import threading
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

__all__ = ["Memo"]

V = TypeVar("V")


class Memo(Generic[V]):
    """Values by key, the ``size`` most recently made kept (first in, first out).

    :meth:`get` computes a missing value outside the lock, once: a thread asking for a value
    another thread is computing waits for it. A computation that raises is not cached: each
    waiter then computes the value itself and gets the error itself (so an error in a
    background thread surfaces where the value is used, as it would without the background).
    """

    def __init__(self, size: int = 4) -> None:
        self.size = size
        self._items: dict[Hashable, V] = {}
        self._lock = threading.Lock()
        # the values being computed: the computing thread and an event set when it is done
        self._pending: dict[Hashable, tuple[int, threading.Event]] = {}

    def get(self, key: Hashable, compute: Callable[[], V]) -> V:
        """The value of ``key``: cached, or made by ``compute()`` (here, or by the thread
        already making it)."""
        me = threading.get_ident()
        while True:
            with self._lock:
                if key in self._items:
                    return self._items[key]
                pending = self._pending.get(key)
                if pending is None or pending[0] == me:  # (a thread never waits for itself)
                    done = threading.Event()
                    self._pending[key] = (me, done)
                    break
            pending[1].wait()  # then look again: cached, or (it raised) compute it here
        try:
            value = compute()
            with self._lock:
                while len(self._items) >= self.size:
                    self._items.pop(next(iter(self._items)))
                self._items[key] = value
            return value
        finally:
            with self._lock:
                if self._pending.get(key, (None,))[0] == me:
                    del self._pending[key]
            done.set()

    def __contains__(self, key: Hashable) -> bool:
        with self._lock:
            return key in self._items

    def clear(self) -> None:
        """Forget every value (those being computed are still cached when they are done)."""
        with self._lock:
            self._items.clear()
