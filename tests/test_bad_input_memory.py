"""Requests larger than memory, in a child process under an address-space limit (``ulimit -v``,
``RLIMIT_AS``), issue 23: each must come back as a clean ``facers.SizeError`` naming the
argument and the bytes, and the child must exit normally (an abort is status 134, a segfault
139: both were what these reproducers did).

One child runs the cases one after the other: it warms the kernels up (the thread pool and its
allocator arenas exist before the limit), then for each case builds the inputs (zero pages:
cheap), limits the address space to what it uses plus :data:`HEADROOM`, makes the call and
prints the outcome as a JSON line. A child that dies is reported for the case it was in, and
the cases after it run in a new child.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import facers
import pytest

#: Address space granted above what the child uses when a case starts: far below every case's
#: request, far above what the wrappers need besides it.
HEADROOM = 256 << 20

CHILD = r"""
import json, re, resource, sys
import numpy as np
import facers

HEADROOM = int(sys.argv[1])

def vm():
    with open("/proc/self/status") as f:
        return int(re.search(r"VmSize:\s+(\d+)", f.read()).group(1)) * 1024

def limit():
    resource.setrlimit(resource.RLIMIT_AS, (vm() + HEADROOM, resource.RLIM_INFINITY))

def unlimit():
    resource.setrlimit(resource.RLIMIT_AS, (resource.RLIM_INFINITY, resource.RLIM_INFINITY))

def muscle_displace():
    v = np.zeros((10**8, 3), np.float32)        # 1.2 GB, the issue's reproducer
    return lambda: facers.muscle_displace(v, facers.paper_muscles(), np.full(18, 0.01))

def muscle_player():
    v = np.zeros((10**8, 3), np.float32)
    return lambda: facers.MusclePlayer(v, facers.paper_muscles())

def jaw_rotate():
    v = np.zeros((10**8, 3), np.float32)
    w = np.zeros(10**8, np.float32)
    return lambda: facers.jaw_rotate(v, w, (0, 0, 0), 10.0)

def rbf_eval():
    p = np.zeros((6 * 10**7, 3))                # the issue's reproducer: 1.44 GB of values
    c = np.random.default_rng(0).normal(size=(10, 3))
    return lambda: facers.rbf_eval(p, c, np.zeros((10, 3)), np.zeros((4, 3)), 1.0)

def rbf_fit():
    c = np.random.default_rng(1).normal(size=(20000, 3))   # 3.2 GB a dense matrix
    return lambda: facers.rbf_fit(c, np.zeros(20000), 1.0)

def render_size():
    head = facers.load_generic()                # the issue's reproducer
    return lambda: facers.render(head, size=16384, return_depth=True)

def render_triangles():
    # 8e6 small triangles on a 1000-column grid of 3e6 vertices: 640 MB of triangle setup (the
    # chunks come from malloc's thread arenas, reserved before the limit: beyond its headroom).
    i = np.arange(3 * 10**6)
    v = np.stack([i % 1000, i // 1000, np.zeros_like(i)], axis=1).astype(np.float32)
    k = np.arange(8 * 10**6, dtype=np.uint32) % np.uint32(3 * 10**6 - 1001)
    t = np.stack([k, k + 1, k + 1000], axis=1)
    cam = facers.Camera(np.diag([1.0, -1.0, -1.0]), (-500, 1500, 10), 0.02, (32, 32), 64, 64)
    return lambda: facers.render(v, t, camera=cam)

def warp_out_size():
    img = np.zeros((8, 8, 3), np.uint8)
    pts = [[0, 0], [7, 0], [0, 7]]
    return lambda: facers.warp_piecewise_affine(img, pts, pts, out_size=(16384, 16384))

def warp_40000():
    img = np.zeros((8, 8, 3), np.uint8)         # the issue's reproducer: refused by the limit
    pts = [[0, 0], [7, 0], [0, 7]]
    return lambda: facers.warp_piecewise_affine(img, pts, pts, out_size=(40000, 40000))

def morph_texture():
    a = np.zeros((16384, 16384, 3), np.uint8)
    uv = np.array([[0, 0], [1, 0], [0, 1]], np.float32)
    return lambda: facers.morph_texture(a, uv, a, uv, [[0, 1, 2]], 0.5)

def triangulate():
    p = np.random.default_rng(3).uniform(0, 1000, size=(10**7, 2))
    return lambda: facers.triangulate(p)

def multiband_blend():
    a = np.zeros((8192, 8192, 3), np.uint8)
    m = np.zeros((8192, 8192), np.float32)
    return lambda: facers.blend.multiband_blend(a, a, m, out_dtype=np.uint8)

def as_float_array():
    v = np.zeros((10**8, 3))                   # the float32 copy the wrapper makes: 1.2 GB
    return lambda: facers.muscle_displace(v, facers.paper_muscles(), np.full(18, 0.01))

def abort_here():
    import os
    return os.abort  # what the issue's reproducers did: the test of the harness itself

import facers.blend
facers.render(np.eye(3), [[0, 1, 2]], size=8)   # the thread pool and its arenas, before the limit
facers.rbf_eval(np.eye(3), np.eye(3), np.eye(3), np.zeros((4, 3)), 1.0)
for name in sys.argv[2:]:
    print("@@start", name, flush=True)
    call = globals()[name]()
    limit()
    try:
        call()
        out = {"case": name, "class": None}
    except facers.FacersError as exc:
        out = {"case": name, "class": type(exc).__name__, "message": str(exc),
               "argument": getattr(exc, "argument", None), "nbytes": getattr(exc, "nbytes", None)}
    except BaseException as exc:
        out = {"case": name, "class": "not a FacersError: " + type(exc).__name__,
               "message": str(exc)}
    unlimit()
    del call
    print("@@done", json.dumps(out), flush=True)
"""

#: case → (the argument the error must name, its message must contain this, the bytes asked
#: for at least).
CASES: dict[str, tuple[str, str, int]] = {
    "muscle_displace": ("vertices", "out of memory", 1_200_000_000),
    "muscle_player": ("vertices", "out of memory", 300_000_000),
    "jaw_rotate": ("vertices", "out of memory", 1_200_000_000),
    "rbf_eval": ("points", "(60000000, 3) float64 values", 1_440_000_000),
    "rbf_fit": ("centers", "interpolation system", 20000 * 20000 * 8),
    "render_size": ("size", "out of memory", 16384 * 16384 * 3),
    "render_triangles": ("triangles", "the setup of 8000000 triangles", 8 * 10**6 * 64),
    "warp_out_size": ("out_size", "out of memory", 16384 * 16384 * 3),
    "warp_40000": ("out_size", "more than the limit of 16384 pixels a side", 40000**2 * 4),
    "morph_texture": ("tex_a", "out of memory", 16384 * 16384 * 3),
    "triangulate": ("points", "the triangulation", 10**7 * 256),
    "multiband_blend": ("image_a", "out of memory", HEADROOM // 4),
    "as_float_array": ("vertices", "float32 copy", 1_200_000_000),
}


def _run(names: list[str]) -> dict[str, dict[str, Any]]:
    """Runs the cases in children under the limit; a case whose child died is reported with
    the child's exit status, and the rest run in a new child."""
    package_root = str(Path(facers.__file__).resolve().parents[1])
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([package_root, os.environ.get("PYTHONPATH", "")]),
    }
    results: dict[str, dict[str, Any]] = {}
    todo = list(names)
    while todo:
        proc = subprocess.run(
            [sys.executable, "-c", CHILD, str(HEADROOM), *todo],
            capture_output=True, text=True, env=env, timeout=600,
        )  # fmt: skip
        current = None
        for line in proc.stdout.splitlines():
            if line.startswith("@@start "):
                current = line.split(" ", 1)[1]
            elif line.startswith("@@done "):
                out = json.loads(line.split(" ", 1)[1])
                results[out["case"]] = out
                current = None
        if proc.returncode == 0 and all(n in results for n in todo):
            break
        # The case it was in (or, if it died after the last one, the last one).
        crashed = current if current is not None else todo[-1]
        results[crashed] = {
            "case": crashed,
            "class": f"the child died with status {proc.returncode}",
            "message": proc.stderr[-2000:],
        }
        todo = [n for n in todo if n not in results]
    return results


@pytest.fixture(scope="module")
def outcomes() -> dict[str, dict[str, Any]]:
    if not sys.platform.startswith("linux"):
        pytest.skip("RLIMIT_AS and /proc/self/status: Linux")
    return _run(list(CASES))


@pytest.mark.parametrize("case", list(CASES))
def test_an_allocation_beyond_memory_is_a_size_error(
    case: str, outcomes: dict[str, dict[str, Any]]
) -> None:
    arg, text, least = CASES[case]
    out = outcomes[case]
    assert out["class"] == "SizeError", out
    message = out["message"]
    assert message.startswith(f"{arg}:"), message
    assert text in message, message
    assert out["argument"] == arg
    # The size asked for is in the message, in bytes (and elements, where the core knows them).
    assert out["nbytes"] is None or out["nbytes"] >= least, out
    assert " bytes" in message, message


def test_a_child_that_dies_is_reported_for_its_case() -> None:
    # The harness can fail: an abort (what the reproducers did, status 134 in a shell) is
    # reported for the case it happened in, and the cases after it still run.
    out = _run(["abort_here", "warp_40000"])
    assert out["abort_here"]["class"] == "the child died with status -6", out
    assert out["warp_40000"]["class"] == "SizeError", out
