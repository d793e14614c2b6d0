"""The studio in a browser: page load, a slider change to the page's new frame, idle CPU, and a
dragged keypoint to the updated head (software WebGL here: SwiftShader on the CPU).

Runs ``python -m facers.studio`` on two FRLL faces fitted at 1350² (``../shared/faces/frll``;
synthetic subjects at 1024² when it is missing) and drives Debian's Chromium through
Playwright, as ``tests/test_studio.py`` does. Reported, not asserted. Cases:

- page load: ``goto`` until the face is drawn (new browser context each time);
- slider → frame: from the key press's ``keydown`` in the page to the animation frame after
  the one that drew the new pose (the server's round trip, one draw, the browser showing it);
  the peer is the server-side way
  to show a pose: :meth:`facers.Head.pose`, :func:`facers.render` of the textured face at the
  view's size and a PNG encode (what a page of server-rendered images would wait for, before
  the image's transfer and decode);
- one draw in the page (render + ``readPixels`` of one pixel, forcing the GPU to finish);
- idle: CPU of the server and of the browser's processes over 10 s with the page open and
  untouched, and the frames drawn meanwhile;
- keypoint drag → head: from the drop (``pointerup``) to the re-fitted mesh drawn (its
  vertices sent into the shown face) and to the re-fitted, textured head drawn. The studio's
  :class:`facers.Fit` of the face re-runs the stages downstream of the moved keypoint; the peer
  is the whole fit of the same photos with the same keypoints (:func:`facers.customize`, what
  the studio's phase 1 ran per drag). In-process, the Fit's mesh and texture stages alone.

Run: ``python benches/bench_studio.py`` (``--quick`` for fewer repeats).
"""

from __future__ import annotations

import os
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path
from typing import Any

import cv2

sys.path.insert(0, str(Path(__file__).parent))
import facers
from _harness import median_seconds, report

CHROMIUM = "/usr/lib/chromium/chromium"
FRLL = Path(__file__).resolve().parents[1].parent / "shared" / "faces" / "frll"
TICK = os.sysconf("SC_CLK_TCK")


def fitted_faces(folder: Path) -> tuple[list[Path], str]:
    """Two fitted, textured faces: FRLL 001 and 005 at 1350², else synthetic subjects."""
    out = []
    if (FRLL / "001" / "front.jpg").exists():
        for sub in ("001", "005"):
            d = FRLL / sub
            face = facers.customize(
                d / "front.jpg", d / "profile_left.jpg", d / "profile_right.jpg"
            )
            out.append(face.save(folder / f"{sub}.face"))
        return out, "FRLL 001 and 005, 1350²"
    from facers.fit.truth import subject_keypoints

    for seed in (1, 2):
        sub = facers.synthetic_subject(seed, size=1024)
        face = facers.customize(sub.front, sub.left, sub.right, keypoints=subject_keypoints(sub))
        out.append(face.save(folder / f"s{seed}.face"))
    return out, "synthetic subjects 1 and 2, 1024²"


def cpu_seconds(pids: list[int]) -> float:
    """User + system CPU seconds of the processes (those that are gone count 0)."""
    total = 0
    for pid in pids:
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += int(fields[11]) + int(fields[12])
    return total / TICK


def descendants(root: int) -> list[int]:
    """Every process below ``root`` (the browser's are below the Playwright driver)."""
    parent: dict[int, int] = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                parent[int(d.name)] = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
    out, frontier = [], [root]
    while frontier:
        p = frontier.pop()
        kids = [c for c, pp in parent.items() if pp == p]
        out.extend(kids)
        frontier.extend(kids)
    return out


def start_server(faces: list[Path]) -> tuple[subprocess.Popen[bytes], str, float]:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = dict(os.environ)
    env.pop("PYTEST_CURRENT_TEST", None)
    env["PYTHONPATH"] = os.pathsep.join(
        [str(Path(facers.__file__).parents[1]), env.get("PYTHONPATH", "")]
    )
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-m", "facers.studio", *map(str, faces), "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        env=env,
    )
    url = f"http://127.0.0.1:{port}/"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(url, timeout=5):
                return proc, url, time.perf_counter() - t0
        except OSError:
            time.sleep(0.2)
    proc.kill()
    raise SystemExit("the studio did not start")


STATE = "window.facersStudio.views.head.state()"


def main() -> None:
    from playwright.sync_api import sync_playwright

    quick = "--quick" in sys.argv
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        faces, what = fitted_faces(Path(tmp))
        print(f"faces: {what} (fitted in {time.perf_counter() - t0:.1f} s)")
        proc, url, started = start_server(faces)
        print(f"server start to first answer: {started:.2f} s")
        try:
            with sync_playwright() as p:
                browser = p.chromium.launch(executable_path=CHROMIUM, headless=True)
                run(browser, proc, url, Path(faces[0]), quick)
                browser.close()
        finally:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()


def new_page(browser: Any, url: str) -> tuple[Any, Any, float]:
    ctx = browser.new_context(viewport={"width": 1600, "height": 1000}, device_scale_factor=1)
    page = ctx.new_page()
    page.set_default_timeout(300_000)
    t0 = time.perf_counter()
    page.goto(url)
    page.wait_for_function("document.body.dataset.studioReady === '1'")
    page.wait_for_function(f"{STATE}.frames > 0")
    return ctx, page, time.perf_counter() - t0


def run(
    browser: Any, proc: subprocess.Popen[bytes], url: str, face_path: Path, quick: bool
) -> None:
    loads = []
    for _ in range(2 if quick else 4):
        ctx, page, seconds = new_page(browser, url)
        loads.append(seconds)
        ctx.close()
    print(
        f"page load (goto to the face drawn): median {statistics.median(loads):.2f} s over "
        f"{len(loads)} ({', '.join(f'{s:.2f}' for s in loads)})"
    )

    ctx, page, _ = new_page(browser, url)
    # --- one draw in the page, with and without multisampling (?antialias=0)
    draw_js = """(n) => { const v = window.facersStudio.views.head;
        const gl = v.renderer.getContext();
        const px = new Uint8Array(4);
        const sync = () => gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px);
        v.renderNow(); sync();
        const t0 = performance.now();
        for (let i = 0; i < n; i++) { v.renderNow(); sync(); }
        return (performance.now() - t0) / n; }"""
    n_draws = 5 if quick else 15
    per_draw = page.evaluate(draw_js, n_draws)
    ctx2, page2, _ = new_page(browser, url + "?antialias=0")
    per_draw_1x = page2.evaluate(draw_js, n_draws)
    ctx2.close()
    print(
        f"one draw in the page (560², SwiftShader, forced to finish): {per_draw:.1f} ms with 4x "
        f"multisampling, {per_draw_1x:.1f} ms without (?antialias=0)"
    )

    # --- slider → frame
    page.click("[data-tab=expressions]")
    page.evaluate(
        "window.__keys = []; document.addEventListener('keydown', "
        "() => window.__keys.push(performance.now()), true)"
    )
    slider = page.locator("[data-muscle=Zygomatic_Major_L]")
    slider.focus()
    lat = []
    for i in range(6 if quick else 20):
        seq = page.evaluate(f"{STATE}.pose_seq")
        slider.press("ArrowRight" if i % 2 == 0 else "ArrowLeft")
        page.wait_for_function(f"(s) => {STATE}.drawn_seq > s && {STATE}.pose_seq > s", arg=seq)
        page.wait_for_function(f"{STATE}.shown_ms >= {STATE}.last_frame_ms")
        t_key = page.evaluate("window.__keys[window.__keys.length - 1]")
        t_frame = page.evaluate(f"{STATE}.shown_ms")
        lat.append((t_frame - t_key) / 1e3)
        page.wait_for_timeout(120)
    facers_s = statistics.median(lat)
    face = facers.load(face_path)
    from facers.studio.assets import view_camera

    camera, _ = view_camera(face, "front", (560, 560))

    def server_side() -> None:
        posed = face.pose(contractions={"Zygomatic_Major_L": 0.02})
        img = facers.render(
            posed,
            face.triangles,
            camera=camera,
            texture=face.texture,
            uv=face.uv,
            uv_triangles=face.uv_triangles,
        )
        cv2.imencode(".png", img)

    peer_s = median_seconds(server_side, repeat=5 if quick else 15)
    report(
        f"slider change → the page's new frame (median of {len(lat)}, min "
        f"{min(lat) * 1e3:.0f} ms, max {max(lat) * 1e3:.0f} ms)",
        facers_s,
        "server-side pose + facers.render 560² + PNG",
        peer_s,
    )

    # --- idle
    page.click("[data-tab=head]")
    page.wait_for_timeout(2000)
    me = os.getpid()
    browser_pids = [
        p
        for p in descendants(me)
        if "chrom" in Path(f"/proc/{p}/comm").read_text(errors="ignore").lower()
    ]
    frames0 = page.evaluate(f"{STATE}.frames")
    s0, b0, t0 = cpu_seconds([proc.pid]), cpu_seconds(browser_pids), time.perf_counter()
    page.wait_for_timeout(10_000)
    s1, b1, t1 = cpu_seconds([proc.pid]), cpu_seconds(browser_pids), time.perf_counter()
    frames1 = page.evaluate(f"{STATE}.frames")
    dt = t1 - t0
    print(
        f"idle, page open ({dt:.1f} s): server {100 * (s1 - s0) / dt:.1f} % of a core, browser "
        f"{100 * (b1 - b0) / dt:.1f} % of a core ({len(browser_pids)} processes), "
        f"{frames1 - frames0} frames drawn"
    )

    # --- keypoint drag → head
    page.click("[data-tab=photos]")
    page.wait_for_selector(".facers-keypoint[data-view=front][data-name=chin]")
    page.wait_for_timeout(2000)  # the photos' overlays settle
    page.evaluate(
        "window.__ups = []; document.addEventListener('pointerup', "
        "() => window.__ups.push(performance.now()), true)"
    )
    drags, meshes = [], []
    for k in range(1 if quick else 3):
        before = page.evaluate(f"{STATE}.url")
        previews = page.evaluate(f"{STATE}.positions_loaded")
        box = page.locator(".facers-keypoint[data-view=front][data-name=chin]").bounding_box()
        x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        page.mouse.move(x, y)
        page.mouse.down()
        page.mouse.move(x, y + (4 if k % 2 == 0 else -4), steps=4)
        page.mouse.up()
        page.wait_for_function(f"(u) => {STATE}.url !== u", arg=before, timeout=900_000)
        page.wait_for_function(f"{STATE}.shown_ms >= {STATE}.last_frame_ms")
        t_up = page.evaluate("window.__ups[window.__ups.length - 1]")
        t_frame = page.evaluate(f"{STATE}.shown_ms")
        drags.append((t_frame - t_up) / 1e3)
        if page.evaluate(f"{STATE}.positions_loaded") > previews:
            meshes.append((page.evaluate(f"{STATE}.positions_shown_ms") - t_up) / 1e3)
        page.wait_for_timeout(3000)  # the photos' overlays are redrawn after the head
    from facers.fit import fit_of_face
    from facers.studio.session import Entry

    entry = Entry.from_face("a", face)
    chin = entry.keypoints()["front"]["chin"]["point"]
    ph = face.photos
    user = {v: dict(p) for v, p in entry.user.items()}
    user.setdefault("front", {})["chin"] = [chin[0], chin[1] + 4.0]
    whole_s = median_seconds(
        lambda: facers.customize(ph["front"], ph["left"], ph["right"], keypoints=user),
        repeat=1 if quick else 3,
        warmup=0,
    )
    fit = fit_of_face(face)
    fit.run()
    mesh_t, texture_t = [], []
    for k in range(1 if quick else 3):
        fit.set_keypoint("front", "chin", (chin[0], chin[1] + (4.0 if k % 2 == 0 else -4.0)))
        t0 = time.perf_counter()
        fit.result("face")
        t1 = time.perf_counter()
        fit.run()
        mesh_t.append(t1 - t0)
        texture_t.append(time.perf_counter() - t1)
    mesh_part = (
        f"mesh shown after {statistics.median(meshes):.2f} s, " if meshes else "no mesh preview, "
    )
    print(
        f"keypoint drag → re-fitted head (staged Fit): {mesh_part}textured head drawn after "
        f"median {statistics.median(drags):.2f} s over {len(drags)}"
    )
    report(
        "  the Fit in-process: mesh stages + texture after a moved chin",
        statistics.median(mesh_t) + statistics.median(texture_t),
        "the whole fit with that keypoint (facers.customize)",
        whole_s,
    )
    print(
        f"  of which the mesh stages (to 'face'): {statistics.median(mesh_t):.2f} s, the "
        f"texture: {statistics.median(texture_t):.2f} s"
    )
    ctx.close()


if __name__ == "__main__":
    main()
