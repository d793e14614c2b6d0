"""The texture stage's kernels against what they replace, on a fit's data at 1350²:

- ``facers.render.depth_map`` (the z-buffer alone: the visibility tests of
  :func:`facers.texture.views.hidden_from` and :func:`facers.texture.delight.hidden_from_photo`,
  six a fit) against ``facers.render(..., return_depth=True)``, which also computes the
  normals, allocates the image and shades it, through the front photo's camera, at full and
  at half size;
- ``facers.texture.delight.apply_gain`` (a photo divided by its light's shading, three a fit)
  against OpenCV's chain ``convertScaleAbs(multiply(float32(photo), merge([g, g, g])))``;
- ``facers.texture.fill.diffuse`` (the band masks' heat diffusion over the mesh graph, 160
  steps of 3 masks a fit) against scipy's ``step @ col`` repeated column by column;
- ``facers.texture.raster.TexelRaster.interpolate`` (per-vertex values at the texels, twice a
  fit: the detail band's weights and the coarse colour) against numpy corner by corner
  (``reference_interpolate``).

Each gives the same values, bit for bit (checked here before timing). Measured 2026-12-24
23:59 on FRLL-50 011 (``python3 benches/bench_texture_kernels.py ../shared/faces/frll50/011``,
load average 12 on the 2 cores, CPU medians): the diffusion 57 ms against scipy's 88 ms (1.5x;
38 against 64 ms on one thread), the interpolation at 1.19 million texels 10 ms against 44 ms
(4.4x). CPU seconds beside the wall
times (the kernels run on every core: on a busy machine the CPU figure is the steadier one).

Run: ``python benches/bench_texture_kernels.py [SUBJECT_FOLDER]`` (default the first FRLL
subject of ``../shared/faces/frll``; the fitted face is made once, untextured).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import facers
from _harness import median_cpu_seconds, median_seconds, report
from facers.render import Camera, depth_map
from facers.texture.delight import apply_gain, photo_camera

HERE = Path(__file__).resolve().parents[1]
FRLL = HERE.parent / "shared" / "faces" / "frll"


def main() -> None:
    subjects = sorted(p for p in FRLL.iterdir() if p.is_dir())
    folder = Path(sys.argv[1]) if len(sys.argv) > 1 else subjects[0]
    photos = [folder / f"{v}.jpg" for v in ("front", "profile_left", "profile_right")]
    if not all(p.exists() for p in photos):
        photos = [folder / f"{v}.jpg" for v in ("front", "left", "right")]
    face = facers.fit.Fit(*map(str, photos)).result("face")
    shape = face.photos["front"].shape
    print(f"face: {folder.name}, {len(face.vertices)} vertices, photos {shape}")
    cam = photo_camera(face, "front")
    half = Camera(
        rotation=cam.rotation, translation=cam.translation, focal=cam.focal / 2,
        principal=(cam.principal + 0.5) / 2 - 0.5, width=cam.width // 2, height=cam.height // 2,
    )  # fmt: skip
    normals = facers.export.vertex_normals(face.vertices, face.triangles)
    for c in (cam, half):
        ours = depth_map(face.vertices, face.triangles, camera=c)
        _, theirs = facers.render(face.vertices, face.triangles, camera=c, normals=normals,
                                  return_depth=True)  # fmt: skip
        assert ours.tobytes() == theirs.tobytes(), "depth maps differ"
        run_ours = lambda c=c: depth_map(face.vertices, face.triangles, camera=c)  # noqa: E731
        run_theirs = lambda c=c: facers.render(  # noqa: E731
            face.vertices, face.triangles, camera=c, normals=normals, return_depth=True
        )
        report(f"depth map {c.width}x{c.height} (wall)", median_seconds(run_ours),
               "render(return_depth=True)", median_seconds(run_theirs))  # fmt: skip
        report(f"depth map {c.width}x{c.height} (CPU)", median_cpu_seconds(run_ours),
               "render(return_depth=True)", median_cpu_seconds(run_theirs))  # fmt: skip

    photo = np.ascontiguousarray(face.photos["front"])
    h, w = photo.shape[:2]
    rng = np.random.default_rng(0)
    gain = cv2.resize(rng.uniform(0.6, 1.8, (h // 20, w // 20)).astype(np.float32), (w, h))
    gain[::97, ::89] = 0.5  # exact ties: x.5 rounds to even in both
    gain[1::97, ::89] = 2.5

    def opencv() -> Any:
        scaled = cv2.multiply(photo.astype(np.float32), cv2.merge([gain, gain, gain]))
        return cv2.convertScaleAbs(scaled)

    assert apply_gain(photo, gain).tobytes() == opencv().tobytes(), "gains differ"
    report(f"gain on a {w}x{h} photo (wall)", median_seconds(lambda: apply_gain(photo, gain)),
           "OpenCV multiply+convertScaleAbs", median_seconds(opencv))  # fmt: skip
    report(f"gain on a {w}x{h} photo (CPU)", median_cpu_seconds(lambda: apply_gain(photo, gain)),
           "OpenCV multiply+convertScaleAbs", median_cpu_seconds(opencv))  # fmt: skip

    # the band masks' diffusion and the texels' interpolation, on the texture's own graph and
    # raster (what compose makes)
    from facers.texture.compose import _topology, layout
    from facers.texture.fill import diffuse
    from facers.texture.raster import reference_interpolate

    step = _topology(np.asarray(face.triangles, np.int64), len(face.vertices)).step
    masks = (rng.integers(0, 3, (len(face.vertices), 3)) == 1).astype(np.float64)

    def scipy_diffuse() -> Any:
        cols = []
        for c in range(3):
            col = np.ascontiguousarray(masks[:, c])
            for _ in range(160):
                col = step @ col
            cols.append(col)
        return np.stack(cols, axis=1)

    assert diffuse(masks, step, 160).tobytes() == scipy_diffuse().tobytes(), "diffusions differ"
    run_diffuse = lambda: diffuse(masks, step, 160)  # noqa: E731
    report(f"diffusion, 160 steps x 3 on {len(masks)} vertices (CPU)",
           median_cpu_seconds(run_diffuse), "scipy column by column",
           median_cpu_seconds(scipy_diffuse))  # fmt: skip
    atlas, _, raster = layout(face, face.projection.scale)
    colour = rng.uniform(0, 255, (len(atlas.uv), 3))
    assert raster.interpolate(colour).tobytes() == reference_interpolate(raster, colour).tobytes()
    report(f"interpolation at {len(raster.flat)} texels x 3 (CPU)",
           median_cpu_seconds(lambda: raster.interpolate(colour)), "numpy corner by corner",
           median_cpu_seconds(lambda: reference_interpolate(raster, colour)))  # fmt: skip


if __name__ == "__main__":
    main()
