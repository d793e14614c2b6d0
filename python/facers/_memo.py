"""Process-wide caches that several threads fill at once: thread-safe and single flight (a
value is made once, by the first thread asking; the others wait for it). The texture stage's
layout, texel raster and mesh graph (:mod:`facers.texture`), which the fit's background
preparation (:func:`facers.fit.texture.prepare_texture`) and the stage both ask for, and the
photos' content cache (:mod:`facers.fit.photos`) are such caches."""

from __future__ import annotations

import threading
from collections.abc import Callable, Hashable
from typing import Any, TypeVar

__all__ = ["Memo"]

T = TypeVar("T")


class Memo:
    """Values by key, the ``size`` most recently made kept (first in, first out).

    :meth:`get` computes a missing value outside the lock, once: a thread asking for a value
    another thread is computing waits for it. A computation that raises is not cached: each
    waiter then computes the value itself and gets the error itself (so an error in a
    background thread surfaces where the value is used, as it would without the background).

    A subclass keeps its values its own way by overriding :meth:`_lookup` and :meth:`_store`
    (both called with the lock held).
    """

    def __init__(self, size: int = 4) -> None:
        self.size = size
        self._items: dict[Hashable, Any] = {}
        self._lock = threading.Lock()
        # the values being computed: the computing thread and an event set when it is done
        self._pending: dict[Hashable, tuple[int, threading.Event]] = {}

    def get(self, key: Hashable, compute: Callable[[], T]) -> T:
        """The value of ``key``: cached, or made by ``compute()`` (here, or by the thread
        already making it)."""
        me = threading.get_ident()
        while True:
            with self._lock:
                found, hit = self._lookup(key)
                if found:
                    return hit  # type: ignore[no-any-return]
                pending = self._pending.get(key)
                if pending is None or pending[0] == me:  # (a thread never waits for itself)
                    done = threading.Event()
                    self._pending[key] = (me, done)
                    break
            pending[1].wait()  # then look again: cached, or (it raised) compute it here
        try:
            value = compute()
            self._prepare(value)
            with self._lock:
                self._store(key, value)
            return value
        finally:
            with self._lock:
                if key in self._pending and self._pending[key][1] is done:
                    del self._pending[key]
            done.set()

    def _lookup(self, key: Hashable) -> tuple[bool, Any]:
        """(whether ``key`` is cached, its value)."""
        if key in self._items:
            return True, self._items[key]
        return False, None

    def _prepare(self, value: Any) -> None:
        """Called on a value made, before it is stored (outside the lock)."""

    def _store(self, key: Hashable, value: Any) -> None:
        """Keep ``value`` (made for ``key``)."""
        while len(self._items) >= self.size:
            self._items.pop(next(iter(self._items)))
        self._items[key] = value

    def __contains__(self, key: Hashable) -> bool:
        with self._lock:
            return self._lookup(key)[0]

    def clear(self) -> None:
        """Forget every value (those being computed are still cached when they are done)."""
        with self._lock:
            self._items.clear()
