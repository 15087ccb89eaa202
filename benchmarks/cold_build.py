"""How long a cold build takes with the SRDF sample before it, against the roadmap check alone, in one run.

    nice -n 10 python benchmarks/cold_build.py [--scenes shelf_3x6 franka_fr3 ...]

For each scene, the workspace (grasps and roadmap) is built twice from an empty cache folder: as slrs builds it
(the SRDF's disabled pairs first tried on random motions in the roadmap's joint box, the pairs found there
checked from the start), and as the baseline (that sample skipped: the pairs are found on the roadmap only, and
the grasps and roadmap built again). Prints both times, their ratio, the pairs each found and whether the two
builds' grasps and roadmaps are identical (they should be: a pair that never touches on the roadmap changes
nothing the build decides).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

import slrs.workspace as workspace  # noqa: E402


def _cold(scene: str, sample: bool) -> tuple[float, workspace.Workspace]:
    original = workspace.sampled_srdf_contacts
    with tempfile.TemporaryDirectory() as cache:
        os.environ["SLRS_CACHE_DIR"] = cache
        if not sample:
            workspace.sampled_srdf_contacts = lambda *a: []  # type: ignore[assignment]
        try:
            t0 = time.perf_counter()
            ws = workspace.load_workspace(scene)
            return time.perf_counter() - t0, ws
        finally:
            workspace.sampled_srdf_contacts = original  # type: ignore[assignment]


def _same(a: workspace.Workspace, b: workspace.Workspace) -> bool:
    x, y = a.roadmap.arrays() | a.grasps.arrays(), b.roadmap.arrays() | b.grasps.arrays()
    return x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x if not k.endswith("build_s"))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="+", default=["shelf_3x6", "franka_fr3", "kinova_gen3_robotiq"])
    args = ap.parse_args()
    print("| Scene | Cold build, sample first (s) | Roadmap check alone (s) | Ratio | Pairs (sample / roadmap) | "
          "Same grasps and roadmap |")
    print("|---|---|---|---|---|---|")
    for scene in args.scenes:
        t_new, new = _cold(scene, True)
        t_old, old = _cold(scene, False)
        pairs = [", ".join("-".join(p[0]) for p in ws.srdf_contacts) or "none" for ws in (new, old)]
        print(f"| {scene} | {t_new:.1f} | {t_old:.1f} | {t_new / t_old:.2f} | {pairs[0]} / {pairs[1]} | "
              f"{'yes' if _same(new, old) else 'NO'} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
