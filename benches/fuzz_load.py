"""The long fuzz run of :func:`facers.load` (issue 23): ``--count`` seeded mutations (default
10 000) of a small textured ``.face`` file, the same mutator as the suite's 2 000
(``tests/face_mutations.py``: raw bytes, members re-zipped with valid CRCs, invalid edits with
a matching digest). The contract: every load raises :class:`facers.FacersIOError` whose message
starts with the file, or returns a face equal to the original; a re-digested invalid edit is
always refused. Prints the outcomes per kind of mutation and every violation; exits 1 if any.

Not a speed benchmark (no peer): ``make bench`` does not run it.

Run: ``python benches/fuzz_load.py [--count 10000] [--seed 0]``.
"""

from __future__ import annotations

import argparse
import collections
import random
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))

import facers
from face_mutations import mutate, same_face, small_face


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=10_000, help="mutations (default 10000)")
    parser.add_argument("--seed", type=int, default=0, help="the mutator's seed (default 0)")
    args = parser.parse_args()
    face = small_face()
    rng = random.Random(args.seed)
    outcomes: collections.Counter[tuple[str, str]] = collections.Counter()
    violations: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        good = face.save(Path(tmp) / "good.face").read_bytes()
        path = Path(tmp) / "fuzzed.face"
        t0 = time.perf_counter()
        for i in range(args.count):
            data, kind, what = mutate(good, rng)
            path.write_bytes(data)
            try:
                got = facers.load(path)
            except facers.FacersIOError as exc:
                outcomes[kind, "refused"] += 1
                if not str(exc).startswith(str(path)):
                    violations.append(f"{i} {what}: message does not start with the file: {exc}")
                continue
            except Exception as exc:  # the violation this run looks for
                violations.append(f"{i} {what}: {type(exc).__name__}: {exc}")
                continue
            if kind == "redigested" or not same_face(got, face):
                violations.append(f"{i} {what}: loaded (other data: {not same_face(got, face)})")
            outcomes[kind, "loaded, equal"] += 1
        dt = time.perf_counter() - t0
    each = dt / args.count * 1e3
    print(f"{args.count} mutations (seed {args.seed}) in {dt:.1f} s ({each:.1f} ms each)")
    for (kind, outcome), n in sorted(outcomes.items()):
        print(f"  {kind:<11} {outcome:<14} {n}")
    print(f"violations: {len(violations)}")
    for line in violations[:50]:
        print("  " + line)
    return 1 if violations else 0


if __name__ == "__main__":
    raise SystemExit(main())
