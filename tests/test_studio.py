"""The studio in a real browser: Debian's Chromium through Playwright, WebGL2 on SwiftShader.

One studio server (``python -m facers.studio a.face b.face`` on 127.0.0.1, a free port) and one
browser for the module; every request the page makes beyond loopback is aborted and recorded.
Screenshots of every panel go to ``$FACERS_STUDIO_SHOTS`` when it is set (the README's).
"""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any
from urllib.parse import urlparse

import cv2
import facers
import numpy as np
import pytest

pytest.importorskip("nicegui")
sync_api = pytest.importorskip("playwright.sync_api")

CHROMIUM = "/usr/lib/chromium/chromium"  # the real binary; /usr/bin/chromium is a wrapper
# photos of the test faces; larger when the README's screenshots are made
FACE_SIZE = 512 if os.environ.get("FACERS_STUDIO_SHOTS") else 256
BACKGROUND = np.array([24, 24, 28])
START_TIMEOUT_S = 90
SHOT_SIZE = (1040, 650)
PYTHON_DIR = Path(facers.__file__).resolve().parent.parent
#: Each running studio server's process, by URL (a test pauses it to play a busy server).
SERVERS: dict[str, subprocess.Popen[bytes]] = {}

pytestmark = pytest.mark.skipif(
    not Path(CHROMIUM).exists(), reason=f"Chromium is not installed ({CHROMIUM})"
)


# --- fixtures ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def faces(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    from facers.fit.truth import subject_keypoints

    folder = tmp_path_factory.mktemp("studio-faces")
    out: dict[str, Any] = {"folder": folder}
    for key, seed in (("a", 1), ("b", 2)):
        sub = facers.synthetic_subject(seed, size=FACE_SIZE)
        face = facers.customize(sub.front, sub.left, sub.right, keypoints=subject_keypoints(sub))
        out[key] = face.save(folder / f"{key}.face")
    return out


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@pytest.fixture(scope="module")
def server(faces: dict[str, Any], tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    port = _free_port()
    env = {k: v for k, v in os.environ.items() if k != "PYTEST_CURRENT_TEST"}
    env["PYTHONPATH"] = os.pathsep.join([str(PYTHON_DIR), env.get("PYTHONPATH", "")])
    log = tmp_path_factory.mktemp("studio-server") / "server.log"
    with open(log, "wb") as out:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "facers.studio",
                str(faces["a"]),
                str(faces["b"]),
                "--port",
                str(port),
            ],
            stdout=out,
            stderr=subprocess.STDOUT,
            env=env,
        )
    url = f"http://127.0.0.1:{port}/"
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            if proc.poll() is not None:
                pytest.fail(f"the studio exited ({proc.returncode}):\n{log.read_text()}")
            try:
                with urllib.request.urlopen(url, timeout=5) as r:
                    if r.status == 200:
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                pytest.fail(f"the studio did not answer in {START_TIMEOUT_S} s:\n{log.read_text()}")
            time.sleep(0.3)
        assert f"facers studio: {url}" in log.read_text()
        SERVERS[url] = proc
        yield url
    finally:
        SERVERS.pop(url, None)
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=15)


@pytest.fixture(scope="module")
def browser() -> Iterator[Any]:
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True)
        try:
            yield b
        finally:
            b.close()


class Studio:
    """A page of the studio, with every non-loopback request aborted and recorded."""

    def __init__(self, browser: Any, url: str) -> None:
        self.url = url
        self.blocked: list[str] = []
        self.requests: list[str] = []
        self.errors: list[str] = []
        self.context = browser.new_context(
            viewport={"width": 1600, "height": 1000}, device_scale_factor=1, accept_downloads=True
        )
        self.page = self.context.new_page()
        self.page.route("**/*", self._route)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.set_default_timeout(120_000)
        t0 = time.perf_counter()
        self.page.goto(url)
        self.page.wait_for_function("document.body.dataset.studioReady === '1'")
        self.load_seconds = time.perf_counter() - t0

    def _route(self, route: Any) -> None:
        url = route.request.url
        self.requests.append(url)
        if urlparse(url).hostname in ("127.0.0.1", "localhost"):
            route.continue_()
        else:
            self.blocked.append(url)
            route.abort()

    def state(self) -> dict[str, Any]:
        return dict(self.page.evaluate("window.facersStudio.views.head.state()"))

    def wait_drawn(self) -> None:
        """Until the view drew the last pose it was sent and no animation runs."""
        self.page.wait_for_function(
            "(() => { const s = window.facersStudio.views.head.state();"
            " return !s.animating && s.drawn_seq === s.pose_seq; })()"
        )
        self.page.wait_for_timeout(100)

    def tab(self, name: str) -> None:
        self.page.click(f"[data-tab={name}]")
        self.page.wait_for_timeout(300)

    def canvas(self) -> np.ndarray:
        png = self.page.locator(".facers-view canvas").screenshot()
        img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
        return np.ascontiguousarray(img[:, :, ::-1])

    def camera(self) -> facers.Camera:
        from facers.studio.assets import camera_from_spec

        return camera_from_spec(self.page.evaluate("window.facersStudio.views.head.get_camera()"))

    def message(self) -> str:
        return str(self.page.locator("[data-role=message]").inner_text())

    def shot(self, name: str) -> None:
        """The page as ``$FACERS_STUDIO_SHOTS/studio-<name>.png``, at 1040 × 650 (README size)."""
        folder = os.environ.get("FACERS_STUDIO_SHOTS")
        if folder:
            Path(folder).mkdir(parents=True, exist_ok=True)
            png = self.page.screenshot()
            img = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)
            img = cv2.resize(img, SHOT_SIZE, interpolation=cv2.INTER_AREA)
            path = Path(folder) / f"studio-{name}.png"
            cv2.imwrite(str(path), img, [cv2.IMWRITE_PNG_COMPRESSION, 9])

    def close(self) -> None:
        self.context.close()


@pytest.fixture(scope="module")
def studio(browser: Any, server: str) -> Iterator[Studio]:
    s = Studio(browser, server)
    yield s
    s.close()


def _mask(image: np.ndarray) -> np.ndarray:
    return np.abs(image.astype(np.int32) - BACKGROUND).sum(axis=2) > 12


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max(1, (a | b).sum()))


def _head_of(studio: Studio, preset: str = "neutral") -> None:
    """Play ``preset`` and wait until the view has drawn its end."""
    studio.tab("expressions")
    seq = studio.state()["pose_seq"]
    studio.page.click(f"[data-preset={preset}]")
    # (the view takes the pose's number once the ease is done: until then the last pose
    # counts as drawn)
    studio.page.wait_for_function(
        "(s) => window.facersStudio.views.head.state().pose_seq > s", arg=seq
    )
    studio.wait_drawn()


def _one_face(studio: Studio) -> None:
    """Back to the current face alone, if a morph is shown (a test that failed midway may
    have left one)."""
    if "pair" not in studio.state()["url"]:
        return
    studio.tab("morph")
    studio.page.click("[data-action=one-face]")
    studio.page.wait_for_function("!window.facersStudio.views.head.state().url.includes('pair')")


def _smile(studio: Studio, above: float) -> Any:
    """Three PageUp on the left Zygomatic Major's slider, until its weight is ``above``."""
    slider = studio.page.locator("[data-muscle=Zygomatic_Major_L]")
    slider.focus()
    for _ in range(3):
        slider.press("PageUp")
    studio.page.wait_for_function(
        "(w) => window.facersStudio.views.head.state().influences.Zygomatic_Major_L > w",
        arg=above,
    )
    studio.wait_drawn()
    return slider


# --- tests ------------------------------------------------------------------------------------


def test_page_loads_with_only_loopback(browser: Any, server: str) -> None:
    s = Studio(browser, server)
    try:
        assert s.blocked == [], f"the page asked beyond loopback: {s.blocked}"
        assert any("/studio/files/" in u and ".glb" in u for u in s.requests)
        state = s.state()
        assert state["frames"] >= 1 and len(state["influences"]) == 18
        assert s.errors == []
        s.page.wait_for_timeout(1500)
        assert s.blocked == []
        idle = s.state()["frames"]
        s.page.wait_for_timeout(1000)
        assert s.state()["frames"] == idle, "the view draws while nothing changes"
    finally:
        s.close()


def _other_address() -> str | None:
    """A non-loopback IPv4 address of this machine, if it has one."""
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.connect(("192.0.2.1", 9))  # a UDP "connect" sends nothing: it picks a route
            address = str(sock.getsockname()[0])
    except OSError:
        return None
    return None if address.startswith("127.") or address == "0.0.0.0" else address


def test_server_listens_on_loopback_only(server: str) -> None:
    other = _other_address()
    if other is None:
        pytest.skip("this machine has no address beside loopback")
    port = urlparse(server).port
    with socket.socket() as sock:
        sock.settimeout(5)
        assert sock.connect_ex((other, port)) != 0, f"the studio answers on {other}:{port}"


def test_slider_changes_weight_and_image(studio: Studio, faces: dict[str, Any]) -> None:
    _head_of(studio)
    before = studio.canvas()
    slider = _smile(studio, 0.25)
    value = float(slider.get_attribute("aria-valuenow") or "nan")
    scale = facers.export.head_rig(facers.load(faces["a"])).extras["target_contraction"][1]
    state = studio.state()
    assert state["influences"]["Zygomatic_Major_L"] == pytest.approx(value / scale, rel=1e-6)
    assert state["influences"]["Zygomatic_Major_R"] == 0
    after = studio.canvas()
    changed = np.abs(after.astype(int) - before.astype(int)).max(axis=2) > 8
    assert changed.sum() > 200, "the smile did not change the picture"
    # the left mouth corner is on the image's right in a front view
    cols = np.nonzero(changed)[1]
    assert np.median(cols) > after.shape[1] / 2
    studio.shot("expressions")


def test_preset_eases_in(browser: Any, server: str, faces: dict[str, Any]) -> None:
    """From neutral a preset eases in over 0.6 s, steadily, to its weights. Timed on the page's
    own clock (Playwright's, installed on a page of its own and stepped 20 ms at a time): a
    browser starved of CPU draws every step all the same."""
    from facers.export import head_rig

    rig = head_rig(facers.load(faces["a"]))
    weights = dict(zip(rig.extras["muscles"], rig.presets["surprise"][0], strict=True))
    muscle = max(weights, key=lambda m: weights[m])
    w = weights[muscle]
    page_studio = Studio(browser, server)
    try:
        _head_of(page_studio)
        page = page_studio.page
        page.clock.install()
        page.clock.pause_at(page.evaluate("Date.now()") + 1000)
        page.click("[data-preset=surprise]")
        samples = []
        for _ in range(500):
            page.clock.run_for(20)
            t, x, moving = page.evaluate(
                """(m) => { const v = window.facersStudio.views.head;
                return [performance.now(), v.state().influences[m], !!v.animation]; }""",
                muscle,
            )
            samples.append((t, x, moving))
            if not moving and x == pytest.approx(w, abs=1e-6):
                break
            if not moving:
                page.wait_for_timeout(10)  # (the preset's pose still on its way from the server)
    finally:
        page_studio.close()
    s = np.array(samples, float)
    moving = s[s[:, 2] > 0]
    assert len(moving) >= 10, f"the ease took {len(moving)} steps of 20 ms"
    assert moving[0, 1] < 0.5 * w, moving
    assert np.all(np.diff(s[:, 1]) >= -1e-9), "the preset did not ease in steadily"
    assert s[-1, 1] == pytest.approx(w, abs=1e-6)
    between = moving[(moving[:, 1] > 0.02 * w) & (moving[:, 1] < 0.98 * w)]
    assert len(between) >= 5, "the preset jumped to its pose"
    assert 500 <= s[-1, 0] - moving[0, 0] <= 700  # ms: the ease lasts 0.6 s


def test_preset_sets_table2_weights(studio: Studio, faces: dict[str, Any]) -> None:
    from facers.export import head_rig

    rig = head_rig(facers.load(faces["a"]))
    for preset in ("surprise", "happy"):
        _head_of(studio, preset)
        state = studio.state()
        weights, jaw = rig.presets[preset]
        for name, w in zip(rig.extras["muscles"], weights, strict=True):
            assert state["influences"][name] == pytest.approx(w, abs=1e-6), name
        assert state["jaw_deg"] == pytest.approx(jaw)
        shown = studio.page.locator("[data-muscle=Zygomatic_Major_R]").get_attribute(
            "aria-valuenow"
        )  # the slider shows the preset's contraction
        assert float(shown or "nan") == pytest.approx(
            facers.PRESETS[preset].contractions["Zygomatic_Major"]
        )


@pytest.mark.parametrize(
    ("view", "projection"), [("front", "Orthographic"), ("three_quarter", "Perspective")]
)
def test_neutral_silhouette_matches_render(
    studio: Studio, faces: dict[str, Any], view: str, projection: str
) -> None:
    _head_of(studio)
    studio.tab("head")
    studio.page.get_by_text(projection, exact=True).click()
    studio.page.click(f"[data-view={view}]")
    studio.page.wait_for_timeout(300)
    studio.wait_drawn()
    camera = studio.camera()
    assert camera.projection == projection.lower()
    image = studio.canvas()
    face = facers.load(faces["a"])
    want = facers.render(face, camera=camera)
    iou = _iou(_mask(image), _mask(want))
    assert iou >= 0.95, iou
    both = _mask(image) & _mask(want)
    # the same shading too: ambient + Lambert on the texture's values
    assert np.abs(image.astype(int) - want.astype(int))[both].mean() < 6
    if view == "front":
        studio.shot("head")
    studio.page.get_by_text("Orthographic", exact=True).click()


def test_neck_fades_from_below_as_render_does(studio: Studio, faces: dict[str, Any]) -> None:
    # From slightly below, the neck's cut would show as a disc: the view fades the neck into its
    # background over facers.neck_fade's heights, as facers.render does.
    from facers.studio.assets import camera_spec

    _one_face(studio)
    _head_of(studio)
    face = facers.load(faces["a"])
    now = studio.camera()
    a = math.radians(25.0)
    rot = np.array(
        [[1.0, 0.0, 0.0], [0.0, -math.cos(a), -math.sin(a)], [0.0, math.sin(a), -math.cos(a)]]
    )  # 25° below the front, looking up
    q = np.asarray(face.vertices, np.float64) @ rot.T
    lo, hi = q.min(axis=0), q.max(axis=0)
    f = 0.9 * min(now.width, now.height) / float((hi - lo)[:2].max())
    centre = (lo + hi) / 2
    cam = facers.Camera(
        rot, np.array([-centre[0], -centre[1], 1.0 - lo[2]]), f,
        np.array([(now.width - 1) / 2, (now.height - 1) / 2]), now.width, now.height,
    )  # fmt: skip
    try:
        studio.page.evaluate(
            "(c) => window.facersStudio.views.head.set_camera(c)", camera_spec(cam)
        )
        studio.page.wait_for_timeout(300)
        studio.wait_drawn()
        image = studio.canvas()
    finally:
        studio.tab("head")
        studio.page.click("[data-view=front]")
    want, depth = facers.render(face, camera=cam, return_depth=True)
    plain = facers.render(face, camera=cam, fade=False)
    assert _iou(_mask(image), _mask(want)) >= 0.95
    # the cap, seen from below, is background in both; unfaded it would not be
    top, bottom = facers.neck_fade(face)
    rows, cols = np.nonzero(np.isfinite(depth))
    pts = np.stack([(cols - cam.principal[0]) / f, (rows - cam.principal[1]) / f,
                    depth[rows, cols]], axis=1)  # fmt: skip
    y = ((pts - cam.translation) @ rot)[:, 1]
    cap = y < bottom + 0.05 * (top - bottom)
    assert cap.sum() > 100
    assert _mask(plain)[rows[cap], cols[cap]].mean() >= 0.9  # unfaded: a disc
    assert _mask(image)[rows[cap], cols[cap]].mean() < 0.05  # the view: background


def test_morph_slider_ends_show_the_two_faces(studio: Studio, faces: dict[str, Any]) -> None:
    _head_of(studio)
    studio.tab("head")
    studio.page.click("[data-view=three_quarter]")
    studio.tab("morph")
    studio.page.click("[data-action=show-morph]")
    studio.page.wait_for_function("window.facersStudio.views.head.state().url.includes('pair')")
    slider = studio.page.locator("[data-role=morph-t]")
    a, b = facers.load(faces["a"]), facers.load(faces["b"])
    shots = {}
    for key, t in (("End", 1.0), ("Home", 0.0)):
        slider.focus()
        slider.press(key)
        studio.page.wait_for_function(f"window.facersStudio.views.head.state().t === {t}")
        studio.wait_drawn()
        shots[t] = (studio.canvas(), studio.camera())
    for t, (image, camera) in shots.items():
        want, other = (a, b) if t == 0 else (b, a)
        ref, wrong = facers.render(want, camera=camera), facers.render(other, camera=camera)
        both = _mask(image) & _mask(ref)
        diff = np.abs(image.astype(int) - ref.astype(int))[both].mean()
        diff_other = np.abs(image.astype(int) - wrong.astype(int))[both & _mask(wrong)].mean()
        assert _iou(_mask(image), _mask(ref)) >= 0.95
        assert diff < 6 and diff < 0.5 * diff_other, (t, diff, diff_other)
    # Halfway, for the screenshot: five PageUp (0.1 each) pressed while the server cannot
    # answer (paused), as on a busy machine: every press counts (the slider moves in the
    # browser, the server follows with its last value).
    server = SERVERS[studio.url]
    server.send_signal(signal.SIGSTOP)
    try:
        for _ in range(5):
            slider.press("PageUp")
            studio.page.wait_for_timeout(120)  # (longer than the slider's 50 ms throttle)
    finally:
        server.send_signal(signal.SIGCONT)
    studio.page.wait_for_function("Math.abs(window.facersStudio.views.head.state().t - 0.5) < 1e-6")
    studio.wait_drawn()
    studio.shot("morph")
    # The expression sliders apply to the morph: each face's target, weighted by t.
    t = studio.state()["t"]
    assert 0 < t < 1
    before = studio.canvas()
    studio.tab("expressions")
    _smile(studio, 0.1)
    inf = studio.state()["influences"]
    w = inf["Zygomatic_Major_L"] + inf["Zygomatic_Major_L@b"]
    assert inf["Zygomatic_Major_L@b"] == pytest.approx(t * w, rel=1e-5)
    changed = np.abs(studio.canvas().astype(int) - before.astype(int)).max(axis=2) > 8
    assert changed.sum() > 100, "the smile did not change the morph"
    _head_of(studio)
    _one_face(studio)


def _download(studio: Studio, selector: str, folder: Path) -> Path:
    with studio.page.expect_download() as info:
        studio.page.click(selector)
    d = info.value
    path = folder / d.suggested_filename
    d.save_as(path)
    return path


def test_downloads_are_valid_files(studio: Studio, tmp_path: Path) -> None:
    import pygltflib
    import trimesh

    _head_of(studio, "happy")
    studio.tab("export")
    glb = _download(studio, "[data-export=glb]", tmp_path)
    gltf = pygltflib.GLTF2().load(str(glb))
    mesh = gltf.meshes[0]
    assert len(mesh.primitives[0].targets) == 18 and len(gltf.animations) == 6
    happy = gltf.extras["facers"]["presets"]["happy"]["weights"]
    np.testing.assert_allclose(mesh.weights, happy, atol=1e-6)  # the shown pose is the default
    scene = trimesh.load(glb, force="scene")
    assert sum(len(g.vertices) for g in scene.geometry.values()) > 1000
    zipped = _download(studio, "[data-export=obj]", tmp_path)
    with zipfile.ZipFile(zipped) as z:
        names = z.namelist()
        assert sorted(Path(n).suffix for n in names) == [".mtl", ".obj", ".png"]
        z.extractall(tmp_path / "obj")
    obj = next((tmp_path / "obj").glob("*.obj"))
    loaded = trimesh.load(obj, force="mesh", process=False)
    assert len(loaded.faces) == 52666
    face = facers.load(_download(studio, "[data-export=face]", tmp_path))
    assert face.texture is not None and face.n_vertices == 26331
    studio.shot("export")
    studio.tab("photos")
    kp = _download(studio, "[data-action=save-keypoints]", tmp_path)
    from facers.fit.keypoints import load_keypoints

    assert set(load_keypoints(kp)) == {"front", "left", "right"}
    studio.tab("expressions")
    studio.page.fill("[data-action=record] >> xpath=preceding::input[1]", "0.5")
    video = _download(studio, "[data-action=record]", tmp_path)
    cap = cv2.VideoCapture(str(video))
    frames = 0
    while cap.read()[0]:
        frames += 1
    cap.release()
    assert frames == 15 and video.suffix == ".mp4"


def _upload(studio: Studio, which: str, name: str, data: bytes) -> None:
    types = {".jpg": "image/jpeg", ".json": "application/json", ".txt": "text/plain"}
    studio.page.locator(f"[data-upload={which}] input[type=file]").set_input_files(
        files=[{"name": name, "mimeType": types.get(Path(name).suffix, ""), "buffer": data}]
    )


def test_bad_uploads_get_a_message(studio: Studio) -> None:
    studio.tab("photos")
    opener = studio.page.locator("[data-role=open]")
    opener.locator(".q-expansion-item__container > .q-item").first.click()
    cases = [
        (
            "face",
            "broken.face",
            b"PK\x03\x04 not a face",
            "broken.face: not a readable facers face file",
        ),
        ("front", "front.jpg", b"GIF89a nonsense", "front.jpg: not an image"),
        ("front", "notes.txt", b"some text", "refused: the studio takes images"),
        ("keypoints", "kp.json", b"{not json", "kp.json: not valid JSON"),
        ("keypoints", "kp.json", b'{"front": {"nose": [1, 2]}}', "unknown keypoint 'nose'"),
        ("keypoints", "big.json", b" " * (2**20 + 10), "at most 1 MB"),
    ]
    for which, name, data, expected in cases:
        _upload(studio, which, name, data)
        studio.page.wait_for_function(
            "(t) => document.querySelector('[data-role=message]').innerText.includes(t)",
            arg=expected,
        )
    assert studio.state()["url"] is not None  # the face shown before is still shown


def _glb_vertices(studio: Studio, url: str) -> np.ndarray:
    import pygltflib

    body = studio.page.request.get(
        urlparse(studio.page.url)._replace(path=url.split("?")[0]).geturl()
    ).body()
    gltf = pygltflib.GLTF2.load_from_bytes(body)
    acc = gltf.accessors[gltf.meshes[0].primitives[0].attributes.POSITION]
    view = gltf.bufferViews[acc.bufferView]
    return np.frombuffer(gltf.binary_blob(), np.float32, acc.count * 3, view.byteOffset).reshape(
        -1, 3
    )


def test_keypoint_drag_refits_mesh_and_view(
    studio: Studio, faces: dict[str, Any], tmp_path: Path
) -> None:
    from facers.fit import RecordedDetector
    from facers.fit.report import normalized_keypoints

    _one_face(studio)
    _head_of(studio)
    studio.tab("head")
    studio.page.click("[data-view=front]")
    studio.wait_drawn()
    studio.tab("photos")
    before_url = studio.state()["url"]
    before = _glb_vertices(studio, before_url)
    previews = studio.state()["positions_loaded"]
    image_before = studio.canvas()
    chin = studio.page.locator(".facers-keypoint[data-view=front][data-name=chin]")
    chin.wait_for()
    box = chin.bounding_box()
    assert box is not None
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    studio.page.mouse.move(x, y)
    studio.page.mouse.down()
    for k in range(1, 6):
        studio.page.mouse.move(x, y + 3 * k)
    studio.page.mouse.up()
    studio.page.wait_for_function(
        "(u) => window.facersStudio.views.head.state().url !== u", arg=before_url, timeout=180_000
    )
    studio.wait_drawn()
    state = studio.state()
    # The re-fitted mesh was shown first (its vertices sent into the loaded face), then the
    # textured face.
    assert state["positions_loaded"] == previews + 1
    after = _glb_vertices(studio, state["url"])
    # (the .glb's vertex count follows the texture's seam, which may change with the fit)
    kept = {tuple(v) for v in np.round(before, 4).tolist()}
    new = sum(tuple(v) not in kept for v in np.round(after, 4).tolist())
    assert new > 0.5 * len(after), f"the fitted mesh did not change ({new} vertices moved)"
    assert (
        np.abs(studio.canvas().astype(int) - image_before.astype(int)).max(axis=2) > 8
    ).sum() > 100
    assert "front chin moved: fitted" in studio.page.locator("[data-role=fit-status]").inner_text()
    # What is shown is a fresh fit of the face's photos with the user's keypoints (the face
    # was fitted with all of them given, so no detector runs).
    user = json.loads(
        studio.page.locator("[data-role=user-keypoints]").get_attribute("data-points") or "{}"
    )
    loaded = facers.load(faces["a"])
    assert user["front"]["chin"][1] > normalized_keypoints(loaded)["front"]["chin"][1] + 5
    p = loaded.photos
    fresh = facers.customize(
        p["front"], p["left"], p["right"], keypoints=user,
        detector=RecordedDetector(normalized_keypoints(loaded)),
    )  # fmt: skip
    studio.tab("export")
    shown = facers.load(_download(studio, "[data-export=face]", tmp_path))
    np.testing.assert_array_equal(shown.vertices, fresh.vertices)
    studio.tab("photos")
    studio.page.wait_for_selector("[data-role=residuals] tbody tr")
    studio.shot("photos")
    saved = _download(studio, "[data-action=save-keypoints]", tmp_path)
    dragged = _glb_vertices(studio, studio.state()["url"])

    def step(action: str) -> np.ndarray:  # undo or redo: the kept fit, shown again
        url = studio.state()["url"]
        studio.page.click(f"[data-action={action}]")
        studio.page.wait_for_function(
            "(u) => window.facersStudio.views.head.state().url !== u", arg=url, timeout=180_000
        )
        return _glb_vertices(studio, studio.state()["url"])

    # Undo: the face as it was loaded, again; redo: the dragged fit; undo again.
    np.testing.assert_array_equal(step("undo"), before)
    np.testing.assert_array_equal(step("redo"), dragged)
    np.testing.assert_array_equal(step("undo"), before)
    # The saved keypoints JSON (original photo pixels) loaded again: the dragged fit.
    url = studio.state()["url"]
    _upload(studio, "keypoints", saved.name, saved.read_bytes())
    studio.page.wait_for_function(
        "(u) => window.facersStudio.views.head.state().url !== u", arg=url, timeout=180_000
    )
    assert (
        f"keypoints from {saved.name}: fitted"
        in studio.page.locator("[data-role=fit-status]").inner_text()
    )
    again = json.loads(
        studio.page.locator("[data-role=user-keypoints]").get_attribute("data-points") or "{}"
    )
    for view, points in user.items():  # (the JSON: every keypoint, to a millionth of a pixel)
        got = [again[view][n] for n in points]
        np.testing.assert_allclose(got, list(points.values()), atol=1e-5)
    # (the JSON's pixels went through the photos' transforms and back: the dragged fit again;
    # a 0.01 px rounding tipped the fit's discrete choices by up to 0.03 units. Nearest
    # vertices, not vertex by vertex: the .glb's vertices follow the texture's seam.)
    from scipy.spatial import cKDTree

    loaded_again = _glb_vertices(studio, studio.state()["url"])
    for a, b in ((loaded_again, dragged), (dragged, loaded_again)):
        d = cKDTree(b).query(a)[0]
        assert d.max() < 1e-4, (np.quantile(d, 0.99), d.max())


def test_overlays_draw_wireframe_and_feature_lines(studio: Studio) -> None:
    _one_face(studio)
    _head_of(studio)
    studio.tab("head")
    studio.page.click("[data-view=three_quarter]")
    studio.wait_drawn()
    before = studio.canvas()
    studio.page.get_by_text("Feature lines", exact=True).click()
    studio.page.get_by_text("Wireframe", exact=True).click()
    studio.page.wait_for_function(
        "(() => { const o = window.facersStudio.views.head.state().overlays;"
        " return o.lines && o.wireframe; })()"
    )
    studio.page.wait_for_timeout(300)
    after = studio.canvas().astype(int)

    def green(img: np.ndarray) -> int:  # the feature lines are drawn in (0, 220, 0)
        return int((img[:, :, 1] - np.maximum(img[:, :, 0], img[:, :, 2]) > 60).sum())

    assert green(after) > green(before.astype(int)) + 100
    studio.shot("head-overlays")
    studio.page.get_by_text("Feature lines", exact=True).click()
    studio.page.get_by_text("Wireframe", exact=True).click()
