"""Sweep summaries: the Wilson 95 % interval, success per randomized factor, and the
``summary.json`` / ``summary.md`` / ``summary.png`` files of ``routing sweep``
(docs/experiments.md). Pure functions of the episodes' result dicts; :mod:`routing.sweep` runs
the episodes and re-exports these names.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

Z95 = 1.959963984540054


def wilson95(successes: int, n: int) -> tuple[float, float]:
    """Wilson score 95 % interval of a success rate (0, 1 when n == 0)."""
    if n <= 0:
        return 0.0, 1.0
    p = successes / n
    z2 = Z95 * Z95
    den = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / den
    half = Z95 * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / den
    # exact ends at 0 and n successes (centre - half rounds to 5.6e-17 for e.g. n = 3)
    low = 0.0 if successes <= 0 else max(0.0, centre - half)
    high = 1.0 if successes >= n else min(1.0, centre + half)
    return low, high


def json_default(obj: Any) -> Any:
    """``json.dumps(default=...)`` of the result files: arrays as lists, paths as text, the rest
    as its repr."""
    if hasattr(obj, "tolist"):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    return repr(obj)


def failed_node(result: dict[str, Any]) -> str | None:
    """Path of the deepest failed leaf of a run result (or of the first error's node)."""
    errs = [e.get("path") for e in result.get("errors") or [] if e.get("path")]
    if errs:
        return errs[0]
    nodes = result.get("node_durations") or {}
    failed = [p for p, v in nodes.items() if isinstance(v, dict) and v.get("status") == "FAILURE"]
    leaves = [p for p in failed if not any(q.startswith(p + "/") for q in nodes)]
    return (leaves or failed or [None])[-1]


def _bins(values: list[float], n: int = 3) -> list[tuple[float, float]]:
    lo, hi = min(values), max(values)
    if hi - lo < 1e-12:
        return [(lo, hi)]
    w = (hi - lo) / n
    return [(lo + i * w, lo + (i + 1) * w) for i in range(n)]


def _magnitude(v: Any) -> float | None:
    if isinstance(v, bool):
        return None
    if isinstance(v, (int, float)):
        return float(v)
    if isinstance(v, list) and v and all(isinstance(x, (int, float)) for x in v):
        return float(math.sqrt(sum(float(x) ** 2 for x in v)))
    return None


def group_by_factors(rows: list[tuple[dict[str, Any], bool]]) -> dict[str, dict[str, int]]:
    """{"<factor>=<value or bin>": {"episodes", "successes"}} over the sampled factors of
    (factors, success) rows: choices by value, numbers (vectors: their norm) in 3 bins of
    equal width over the sampled range."""
    out: dict[str, dict[str, int]] = {}
    names = sorted({k for f, _ in rows for k in f})
    for name in names:
        vals = [(f.get(name), ok) for f, ok in rows if name in f]
        nums = [_magnitude(v) for v, _ in vals]
        xs = [x for x in nums if x is not None]
        if len(xs) == len(nums):
            edges = _bins(xs)
            norm = "|" if any(isinstance(v, list) for v, _ in vals) else ""
            for (_v, ok), x in zip(vals, xs, strict=True):
                i = next((j for j, (a, b) in enumerate(edges) if x <= b + 1e-12), len(edges) - 1)
                a, b = edges[i]
                label = f"{name}={norm}{a:.3g}..{b:.3g}{norm}" if b > a else f"{name}={a:.3g}"
                cell = out.setdefault(label, {"episodes": 0, "successes": 0})
                cell["episodes"] += 1
                cell["successes"] += int(ok)
        else:
            for v, ok in vals:
                cell = out.setdefault(f"{name}={v}", {"episodes": 0, "successes": 0})
                cell["episodes"] += 1
                cell["successes"] += int(ok)
    return out


def summarize(tree: str, results: dict[str, dict[str, Any]], wall_s: float,
              extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """The summary.json dict of a sweep's results (keys = seeds)."""
    items = sorted(results.items(), key=lambda kv: int(kv[0]) if kv[0].isdigit() else kv[0])
    n = len(items)
    ok = sum(bool(r.get("success")) for _, r in items)
    lo, hi = wilson95(ok, n)
    rows = [(((r.get("randomized") or {}).get("factors") or {}), bool(r.get("success")))
            for _, r in items]
    failures = [{"seed": int(k) if k.isdigit() else k, "status": r.get("status"),
                 "reason": r.get("reason"), "node": failed_node(r)}
                for k, r in items if not r.get("success")]
    statuses: dict[str, int] = {}
    for _, r in items:
        statuses[str(r.get("status"))] = statuses.get(str(r.get("status")), 0) + 1
    return {"tree": str(tree), "episodes": n, "successes": ok,
            "success_rate": ok / n if n else None, "wilson95": [lo, hi],
            "by": group_by_factors(rows), "failures": failures, "statuses": statuses,
            "wall_s": round(wall_s, 3),
            "sim_s": round(sum(float(r.get("sim_time_s") or 0.0) for _, r in items), 3),
            "episode_wall_s": round(sum(float(r.get("task_wall_s") or 0.0) for _, r in items), 3),
            **(extra or {})}


def summary_markdown(s: dict[str, Any]) -> str:
    """summary.md: the headline, the per-factor table and the failures."""
    rate = "-" if s["success_rate"] is None else f"{100 * s['success_rate']:.0f} %"
    lo, hi = s["wilson95"]
    lines = [f"# Sweep of {s['tree']}", "",
             f"**{s['successes']} / {s['episodes']} episodes succeeded ({rate}; Wilson 95 % "
             f"interval {100 * lo:.0f} - {100 * hi:.0f} %).**", ""]
    opts = {k: s[k] for k in ("seeds", "engine", "workers", "tactile", "backend") if k in s}
    if opts:
        lines += ["Options: " + ", ".join(f"{k} {v}" for k, v in opts.items()) + ".", ""]
    lines += [f"Wall {s['wall_s']:.1f} s for {s['sim_s']:.1f} s of simulated time; "
              f"statuses: " + ", ".join(f"{k} {v}" for k, v in sorted(s["statuses"].items())) + ".",
              ""]
    if s["by"]:
        lines += ["| factor = value | episodes | successes | rate | Wilson 95 % |",
                  "| --- | --- | --- | --- | --- |"]
        for label, c in sorted(s["by"].items(), key=lambda kv: (
                kv[0].partition("=")[0], _value_key(kv[0].partition("=")[2]))):
            a, b = wilson95(c["successes"], c["episodes"])
            lines.append(f"| `{label}` | {c['episodes']} | {c['successes']} | "
                         f"{100 * c['successes'] / max(c['episodes'], 1):.0f} % | "
                         f"{100 * a:.0f} - {100 * b:.0f} % |")
        lines.append("")
    if s["failures"]:
        lines += ["| seed | status | failed node | reason |", "| --- | --- | --- | --- |"]
        for f in s["failures"]:
            reason = str(f["reason"]).replace("|", "/")
            lines.append(f"| {f['seed']} | {f['status']} | {f['node'] or '-'} | {reason} |")
        lines.append("")
    return "\n".join(lines)


def _value_key(value: str) -> tuple[int, float, str]:
    """Sort key of a group label: bins by their lower edge, then other values by name."""
    head = value.strip("|").split("..")[0]
    try:
        return (0, float(head), value)
    except ValueError:
        return (1, 0.0, value)


def _factor_rank(cells: list[tuple[str, dict[str, int]]]) -> tuple[int, float]:
    """Main factors first: choices (presets, shapes), then the widest spread of success rates."""
    rates = [c["successes"] / max(c["episodes"], 1) for _, c in cells]
    numeric = all(_value_key(v)[0] == 0 for v, _ in cells)
    return (int(numeric), -(max(rates) - min(rates)) if rates else 0.0)


def summary_png(s: dict[str, Any], path: Path, max_factors: int = 6) -> bool:
    """Success rate (Wilson 95 % bars) per value of the main factors; False without
    matplotlib or factors."""
    groups: dict[str, list[tuple[str, dict[str, int]]]] = {}
    for label, c in s["by"].items():
        name, _, value = label.partition("=")
        groups.setdefault(name, []).append((value, c))
    if not groups:
        groups = {"all": [("all", {"episodes": s["episodes"], "successes": s["successes"]})]}
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    names = sorted(groups, key=lambda n: _factor_rank(groups[n]))[:max_factors]
    cols = min(3, len(names))
    rows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.2 * rows), squeeze=False)
    for ax, name in zip(axes.ravel(), names, strict=False):
        cells = sorted(groups[name], key=lambda vc: _value_key(vc[0]))
        rates = [c["successes"] / max(c["episodes"], 1) for _, c in cells]
        ci = [wilson95(c["successes"], c["episodes"]) for _, c in cells]
        err = [[max(0.0, r - a) for r, (a, _) in zip(rates, ci, strict=True)],
               [max(0.0, b - r) for r, (_, b) in zip(rates, ci, strict=True)]]
        x = list(range(len(cells)))
        ax.bar(x, rates, yerr=err, capsize=4, color="#6aa0d8")
        ax.set_xticks(x, [f"{v}\n(n={c['episodes']})" for v, c in cells], fontsize=7)
        ax.set_ylim(0, 1.05)
        ax.set_title(name, fontsize=9)
        ax.set_ylabel("success rate")
    for ax in axes.ravel()[len(names):]:
        ax.axis("off")
    lo, hi = s["wilson95"]
    fig.suptitle(f"{Path(s['tree']).name}: {s['successes']}/{s['episodes']} "
                 f"(95 % {100 * lo:.0f}-{100 * hi:.0f} %)", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True


def write_summary(out: Path, s: dict[str, Any]) -> None:
    """summary.json, summary.md and summary.png in ``out`` (the PNG only when the results
    changed)."""
    out.mkdir(parents=True, exist_ok=True)
    keys = ("episodes", "successes", "by", "failures")
    try:
        before = json.loads((out / "summary.json").read_text(encoding="utf-8"))
        same = all(before.get(k) == json.loads(json.dumps(s.get(k), default=json_default))
                   for k in keys) and (out / "summary.png").is_file()
    except (OSError, ValueError):
        same = False
    (out / "summary.json").write_text(json.dumps(s, indent=2, default=json_default) + "\n",
                                      encoding="utf-8")
    (out / "summary.md").write_text(summary_markdown(s), encoding="utf-8")
    if not same:
        summary_png(s, out / "summary.png")
