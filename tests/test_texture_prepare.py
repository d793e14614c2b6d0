"""The texture stage's background preparation (:func:`facers.fit.texture.prepare_texture`): the
layout, its texel raster, the mesh graph and the photos' silhouettes made from the alignment on,
in a thread; the single-flight caches it fills (:class:`facers._memo.Memo`). It gives
the texture a cold stage gives, bit for bit, and an error in it surfaces where the stage uses
the value, as a FacersError, never as a hang."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import facers
import numpy as np
import pytest
from facers._memo import Memo
from facers.errors import FacersError, InputError
from facers.fit import Fit
from facers.fit.photos import clear_cache
from facers.fit.texture import prepare_texture, texture_face
from facers.fit.truth import subject_keypoints
from facers.texture import atlas as atlas_module
from facers.texture import compose as compose_module
from facers.texture import raster as raster_module

SIZE = 384
#: Seconds a fit of the small synthetic subject may take before the test calls it a hang.
PATIENCE = 300.0


def _clear() -> None:
    for memo in (atlas_module._CACHE, raster_module._CACHE, compose_module._TOPOLOGY):
        memo.clear()
    clear_cache()


@pytest.fixture
def cold() -> Iterator[None]:
    """No texture cache of an earlier test: the preparation (or the stage) makes everything."""
    _clear()
    yield
    _clear()


@pytest.fixture(scope="module")
def subject() -> Any:
    return facers.synthetic_subject(7, size=SIZE)


def _fit(subject: Any, **flat: Any) -> Fit:
    return Fit(subject.front, subject.left, subject.right, keypoints=subject_keypoints(subject),
               **flat)  # fmt: skip


def _within(seconds: float, call: Callable[[], Any]) -> Any:
    """``call()`` in a thread; its result or its error, or a failure if it takes longer than
    ``seconds`` (a hang)."""
    box: dict[str, Any] = {}

    def run() -> None:
        try:
            box["value"] = call()
        except BaseException as e:  # handed to the test's thread
            box["error"] = e

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), f"no result after {seconds} s: a hang"
    if "error" in box:
        raise box["error"]
    return box["value"]


def test_memo_makes_a_value_once_for_threads_asking_at_once() -> None:
    memo = Memo(2)
    calls: list[int] = []
    started = threading.Event()

    def slow() -> int:
        started.set()
        time.sleep(0.2)
        calls.append(1)
        return 42

    with ThreadPoolExecutor(max_workers=3) as pool:
        first = pool.submit(memo.get, "k", slow)
        started.wait(5)
        others = [pool.submit(memo.get, "k", slow) for _ in range(2)]
        assert first.result(5) == 42 and [f.result(5) for f in others] == [42, 42]
    assert calls == [1] and "k" in memo
    # bounded: the first in goes first
    memo.get("a", lambda: 1)
    memo.get("b", lambda: 2)
    assert "k" not in memo and "a" in memo and "b" in memo


def test_memo_error_is_not_cached_and_a_waiter_makes_the_value_itself() -> None:
    """A computation that raises while another thread waits for it: the waiter is woken and
    computes the value itself (its own error, or its value); nothing failed is cached."""
    memo = Memo(2)
    inside = threading.Event()

    def failing() -> str:
        inside.set()
        time.sleep(0.2)
        raise InputError("made up: the background failed")

    with ThreadPoolExecutor(max_workers=2) as pool:
        bad = pool.submit(memo.get, "k", failing)
        inside.wait(5)
        good = pool.submit(memo.get, "k", lambda: "made here")
        with pytest.raises(InputError, match="background failed"):
            bad.result(5)
        assert good.result(5) == "made here"
    assert "k" in memo
    with pytest.raises(InputError):
        memo.get("x", failing)
    assert "x" not in memo


def test_preparation_fills_the_caches_the_stage_uses(
    subject: Any, cold: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    """What :func:`prepare_texture` makes is what the stage asks for: after it, the stage
    finds the layout and the raster made (the same objects) and makes none itself."""
    fit = _fit(subject)
    aligned = fit.result("align")
    with ThreadPoolExecutor(max_workers=1) as pool:
        future = prepare_texture(aligned, fit.options.texture, pool)
        assert future is not None
        future.result(PATIENCE)
        # none for a fit without an atlas texture
        for flat in ({"texture": False}, {"method": "mosaic"}):
            assert prepare_texture(aligned, _fit(subject, **flat).options.texture, pool) is None
    _, size, raster = compose_module.layout(aligned.head, aligned.projection.scale)
    assert raster.padding is not None
    made: list[tuple[int, int]] = []
    real = raster_module._make_raster

    def counted(atlas: Any, w: int, h: int) -> Any:
        made.append((w, h))
        return real(atlas, w, h)

    monkeypatch.setattr(raster_module, "_make_raster", counted)
    face = fit.run()
    assert made == []
    assert face.texture is not None and face.texture.shape[:2] == (size[1], size[0])
    assert compose_module.layout(face, face.projection.scale)[2] is raster


def test_background_gives_the_texture_of_a_cold_stage(subject: Any, cold: None) -> None:
    """A fit (whose texture work starts in the background at the alignment) and the texture
    stage run alone on the same face with every cache cleared: the same texture, uv and
    report (but its times), bit for bit."""
    fit = _fit(subject)
    face = fit.run()
    _clear()
    alone = texture_face(fit.result("face"), fit.options.texture)
    assert alone is not None and face.texture is not None
    assert np.array_equal(face.texture, alone.texture)
    assert np.array_equal(face.uv, alone.uv)
    assert np.array_equal(face.uv_triangles, alone.uv_triangles)
    strip = ("seconds", "steps_seconds")
    assert {k: v for k, v in face.report["texture"].items() if k not in strip} == {
        k: v for k, v in alone.report.items() if k not in strip
    }


def _failing_in(thread_prefix: str | None) -> Callable[..., Any]:
    """A raster maker that raises an InputError in threads named ``thread_prefix…`` (every
    thread: None), after a pause (so that the stage may be waiting for it), and makes the
    raster elsewhere."""
    real = raster_module._make_raster

    def make(*args: Any) -> Any:
        name = threading.current_thread().name
        if thread_prefix is None or name.startswith(thread_prefix):
            time.sleep(0.3)
            raise InputError("made up: no raster")
        return real(*args)

    return make


def test_error_in_the_background_is_redone_by_the_stage(
    subject: Any, cold: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The background's raster fails (only there): the stage makes it itself; the fit ends,
    with the texture of a fit without the failure."""
    expected = _fit(subject).run().texture
    _clear()
    monkeypatch.setattr(raster_module, "_make_raster", _failing_in("facers-prefetch"))
    face = _within(PATIENCE, lambda: _fit(subject).run())
    assert face.texture is not None and np.array_equal(face.texture, expected)


def test_error_everywhere_surfaces_as_facers_error_not_a_hang(
    subject: Any, cold: None, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The raster fails wherever it is made (the background first, then the stage that was
    waiting for it): the fit raises the FacersError, within a bound."""
    monkeypatch.setattr(raster_module, "_make_raster", _failing_in(None))
    with pytest.raises(FacersError, match="no raster"):
        _within(PATIENCE, lambda: _fit(subject).run())
    # and a Fit still works once the cause is gone
    monkeypatch.undo()
    assert _within(PATIENCE, lambda: _fit(subject).run()).texture is not None


def test_photo_content_cache_keeps_by_bytes_least_recently_used_first_out() -> None:
    """The photos' content cache is a Memo kept by bytes: the least recently used value goes
    first, a value larger than the bound is not kept, and a cached array is read-only."""
    from facers.fit.photos import _ContentCache

    cache = _ContentCache(3000)
    a = cache.get(("d", "a"), lambda: np.zeros(1000, np.uint8))
    cache.get(("d", "b"), lambda: np.zeros(1000, np.uint8))
    assert not a.flags.writeable
    cache.get(("d", "a"), lambda: np.ones(1000, np.uint8))  # a hit: "a" is the newest now
    cache.get(("d", "c"), lambda: np.zeros(1500, np.uint8))  # over the bound: "b" goes
    assert ("d", "a") in cache and ("d", "c") in cache and ("d", "b") not in cache
    cache.get(("d", "big"), lambda: np.zeros(4000, np.uint8))
    assert ("d", "big") not in cache and ("d", "a") in cache
