"""Run trees/follow_while_holding.yaml in sim and plot the adaptation (docs/skills.md).

    python examples/follow_adaptation_plot.py [--preset usb] [--distance 0.3] [--out FILE.png]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from routing.tactile.plot import plot_adaptation  # noqa: E402
from tests.skills.simtree import TREES, run_tree  # noqa: E402


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--preset", default="usb")
    ap.add_argument("--speed", type=float, default=0.05)
    ap.add_argument("--distance", type=float, default=0.3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "img" / "follow_adaptation.png")
    a = ap.parse_args()
    text = (TREES / "follow_while_holding.yaml").read_text().replace(
        "speed: 0.05", f"speed: {a.speed}").replace("distance: 0.5", f"distance: {a.distance}").replace(
        "preset: usb", f"preset: {a.preset}")
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "fwh.yaml"
        path.write_text(text)
        ep = run_tree(path, seed=a.seed, max_sim_s=60.0)
    nodes = {n.name: n for n in ep.root.iterate()}
    p2v, fol = nodes["ParallelToV"], nodes["FollowWhileHolding"]
    good = sum(e[3] for e in fol.trace)
    print(f"{ep.status}: follow estimates good {good}/{len(fol.trace)}")
    plot_adaptation(getattr(p2v, "trace", []), getattr(fol, "trace", []), a.out,
                    fol.params["shear_threshold_mm"],
                    title=f"{a.preset}, {a.speed} m/s, seed {a.seed}: good {good}/{len(fol.trace)}")
    print(f"plot -> {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
