"""PNG encoding of what a fit writes: facers' encoder (``facers.facefile._png``: the core's
``encode_png``, adaptive row filters and fdeflate's fast DEFLATE) against OpenCV's
``imencode`` at zlib level 1 with the "up" filter (what facers wrote before), on a fitted face's
three photos and texture and an overlay. Prints per image the CPU time of each (median of a few
runs) and the file sizes, and checks that the files decode to the same pixels.

Run: ``python benches/bench_png.py [SUBJECT_FOLDER]`` (default the first FRLL subject of
``../shared/faces/frll``; the face is fitted once).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import facers
from _harness import median_cpu_seconds, report
from facers.facefile import _png
from facers.overlay import overlay

HERE = Path(__file__).resolve().parents[1]
FRLL = HERE.parent / "shared" / "faces" / "frll"


def main() -> None:
    subjects = sorted(p for p in FRLL.iterdir() if p.is_dir())
    folder = Path(sys.argv[1]) if len(sys.argv) > 1 else subjects[0]
    photos = [str(folder / f"{v}.jpg") for v in ("front", "profile_left", "profile_right")]
    face = facers.fit.Fit(*photos).run()
    assert face.texture is not None
    images = {f"photo {v}": face.photos[v] for v in ("front", "left", "right")}
    images["texture"] = face.texture
    images["overlay front"] = overlay(face, "front", face.photos["front"])
    ours_total = theirs_total = 0.0
    for name, img in images.items():
        img = np.ascontiguousarray(img)
        bgr = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
        params = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_FILTER, cv2.IMWRITE_PNG_FILTER_UP]

        def opencv(bgr: Any = bgr, params: list[int] = params) -> Any:
            return cv2.imencode(".png", bgr, params)[1]

        ours, theirs = _png(img), opencv()
        decoded = cv2.cvtColor(cv2.imdecode(ours, cv2.IMREAD_UNCHANGED), cv2.COLOR_BGR2RGB)
        assert np.array_equal(decoded, img), f"{name}: decoded pixels differ"
        t_ours = median_cpu_seconds(lambda img=img: _png(img))
        t_theirs = median_cpu_seconds(opencv)
        ours_total, theirs_total = ours_total + t_ours, theirs_total + t_theirs
        h, w = img.shape[:2]
        report(f"{name} {w}x{h} (CPU; {len(ours) / 1e6:.2f} MB against {len(theirs) / 1e6:.2f})",
               t_ours, "cv2.imencode level 1, up", t_theirs)  # fmt: skip
    report("all five (CPU)", ours_total, "cv2.imencode level 1, up", theirs_total)


if __name__ == "__main__":
    main()
