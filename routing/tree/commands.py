"""``routing run | validate | show | skills | export`` (wired in routing/cli.py)."""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

from routing.errors import ConfigError, RoutingError, choices
from routing.outpaths import make_parent, prepare_out_dir, prepare_out_file
from routing.tree.registry import get_skill

SHOW_FORMATS = ("ascii", "dot", "png")
#: Largest tree drawn as a png (matplotlib's figure grows with the leaves: 1.9 in each).
PNG_MAX_NODES = 400
PNG_MAX_LEAVES = 200


# --------------------------------------------------------------------------------------
# validate


def _include_root_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--include-root", action="append", type=Path, default=[], metavar="DIR",
                        help="a folder includes may read besides the tree's own folder and the "
                             "project's trees/ (repeatable)")


def validate_configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE", help="YAML tree files")
    _include_root_option(parser)


def validate_main(args: argparse.Namespace) -> int:
    """Validate every file; print 'FILE: ok ...' or 'FILE:LINE:COL: message'. Exit 2 on error."""
    from routing.tree.loader import load_tree

    failed = 0
    for f in args.files:
        try:
            tf = load_tree(f, include_roots_extra=args.include_root)
        except RoutingError as exc:
            failed += 1
            print(f"{exc}", file=sys.stderr)
            continue
        nodes = list(tf.root.iterate())
        skills = sorted({n.skill for n in nodes if n.skill})
        includes = len(tf.files) - 1
        print(f"{f}: ok ({len(nodes)} nodes, skills: {', '.join(skills) or '-'}, "
              f"{includes} included file(s), {len(tf.success)} success criteria"
              f"{', scene' if tf.scene_raw is not None else ''})")
        for note in tf.notes:
            print(f"  note: {note}")
    if failed:
        print(f"{failed} of {len(args.files)} file(s) invalid", file=sys.stderr)
        return 2
    return 0


# --------------------------------------------------------------------------------------
# show


def show_configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="YAML tree file")
    parser.add_argument("--format", default="ascii", help="ascii (default), dot or png")
    parser.add_argument("--out", type=Path, default=None, help="output file (png: required)")
    _include_root_option(parser)


def ascii_tree(tf) -> str:
    """The tree as indented text with parameters, ports and decorator arguments."""
    lines: list[str] = [f"{tf.name}  ({tf.path})"]

    def label(n) -> str:
        if n.keyword == "skill":
            text = f"{n.name}: {n.skill}" if n.name != n.skill else n.name
            if n.params:
                text += " (" + ", ".join(f"{k}={_short(v)}" for k, v in n.params.items()) + ")"
            if n.ports:
                # inputs read from the key (key -> port), outputs write it (port -> key)
                spec = getattr(get_skill(n.skill), "SPEC", None)
                outputs = {p.name for p in spec.outputs} if spec is not None else set()
                ins = [f"{k} -> {p}" for p, k in n.ports.items() if p not in outputs]
                outs = [f"{p} -> {k}" for p, k in n.ports.items() if p in outputs]
                text += "  " + ", ".join(ins + outs)
            return text
        args = {k: v for k, v in n.args.items() if k != "explicit_name"}
        kw = n.keyword
        text = f"[{kw}] {n.name}" if n.name != kw else f"[{kw}]"
        if kw == "guard" and args.get("condition_skill"):
            text += f" while {n.children[0].name} succeeds"
        elif kw == "guard":
            text += f" while {args['key']} {args['op']} {args['value']!r}"
        elif args:
            text += " " + " ".join(f"{k}={_short(v)}" for k, v in args.items())
        if n.include_id:
            text += f"  <- include (namespace {n.namespace})"
        return text

    def walk(n, prefix: str, last: bool, top: bool) -> None:
        if top:
            lines.append(label(n))
            child_prefix = ""
        else:
            lines.append(f"{prefix}{'└── ' if last else '├── '}{label(n)}")
            child_prefix = prefix + ("    " if last else "│   ")
        for i, c in enumerate(n.children):
            walk(c, child_prefix, i == len(n.children) - 1, False)

    walk(tf.root, "", True, True)
    return "\n".join(lines) + "\n"


def _short(v) -> str:
    import numpy as np

    if isinstance(v, np.ndarray):
        return "[" + ", ".join(f"{x:g}" for x in v.ravel()[:6]) + (", ...]" if v.size > 6 else "]")
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def _png(tf, out: Path) -> None:
    """Draw the tree with matplotlib (no Graphviz needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    nodes = list(tf.root.iterate())
    leaves = sum(1 for n in nodes if not n.children)
    if leaves > PNG_MAX_LEAVES or len(nodes) > PNG_MAX_NODES:
        raise ConfigError(f"{tf.path}: the tree has {len(nodes)} nodes ({leaves} leaves); a png "
                          f"is drawn for at most {PNG_MAX_NODES} nodes and {PNG_MAX_LEAVES} "
                          "leaves (the picture would be too large to draw); use --format "
                          "ascii or dot")
    pos: dict[int, tuple[float, float]] = {}
    leaf_x = [0]

    def place(n, depth: int) -> float:
        if not n.children:
            x = float(leaf_x[0])
            leaf_x[0] += 1
        else:
            xs = [place(c, depth + 1) for c in n.children]
            x = sum(xs) / len(xs)
        pos[id(n)] = (x, -depth)
        return x

    place(tf.root, 0)
    width = max(4.0, 1.9 * leaf_x[0])
    depth = 1 + max(-y for _, y in pos.values())
    fig, ax = plt.subplots(figsize=(width, 1.3 * depth + 0.6))
    colours = {"composite": "#cfe2ff", "decorator": "#fff3cd", "leaf": "#d1e7dd"}
    from routing.tree.schema import CONSTRUCTS

    for n in nodes:
        x, y = pos[id(n)]
        for c in n.children:
            cx, cy = pos[id(c)]
            ax.plot([x, cx], [y - 0.18, cy + 0.18], color="#666", lw=1, zorder=1)
        kind = CONSTRUCTS[n.keyword].kind
        if n.keyword == "skill":
            text = n.name if n.name == n.skill else f"{n.name}\n({n.skill})"
        else:
            text = f"{n.keyword}\n{n.name}" if n.name != n.keyword else n.keyword
            if n.keyword == "guard" and not n.args.get("condition_skill"):
                text += f"\n{n.args['key']} {n.args['op']} {n.args['value']!r}"
            for k in ("n", "s", "policy"):
                if k in n.args:
                    text += f"\n{k}={_short(n.args[k])}"
        ax.text(x, y, text, ha="center", va="center", fontsize=8, zorder=2,
                bbox={"boxstyle": "round,pad=0.4", "fc": colours.get(kind, "#eee"), "ec": "#333"})
    ax.set_xlim(-0.8, max(leaf_x[0] - 0.2, 0.8))
    ax.set_ylim(-depth + 0.4, 0.6)
    ax.axis("off")
    ax.set_title(f"{tf.name}", fontsize=10)
    fig.tight_layout()
    make_parent(out)
    try:
        fig.savefig(out, dpi=110)
    except OSError as exc:
        raise ConfigError(f"{out}: cannot write ({exc.strerror})") from None
    finally:
        plt.close(fig)


def show_main(args: argparse.Namespace) -> int:
    """Print or write the tree as ascii, Graphviz dot (py_trees.display.dot_tree) or png."""
    from routing.tree.loader import load_tree

    if args.format not in SHOW_FORMATS:
        raise ConfigError(f"--format: unknown format {args.format!r}; {choices(SHOW_FORMATS)}")
    if args.format == "png" and args.out is None:
        raise ConfigError("--format png needs --out PATH.png")
    if args.out is not None:
        prepare_out_file(args.out)
    tf = load_tree(args.file, include_roots_extra=args.include_root)
    if args.format == "png":
        _png(tf, args.out)
        print(f"wrote {args.out}")
        return 0
    if args.format == "dot":
        import py_trees

        try:
            text = py_trees.display.dot_tree(tf.build().root, with_blackboard_variables=False) \
                .to_string()
        finally:
            py_trees.blackboard.Blackboard.clear()
    else:
        text = ascii_tree(tf)
    _emit(text, args.out)
    return 0


def _emit(text: str, out: Path | None) -> None:
    """Write ``text`` to the file ``out`` (creating its folder), or to stdout."""
    if out is not None:
        make_parent(out)
        try:
            out.write_text(text, encoding="utf-8")
        except OSError as exc:
            raise ConfigError(f"{out}: cannot write ({exc.strerror})") from None
        print(f"wrote {out}")
    else:
        sys.stdout.write(text)


# --------------------------------------------------------------------------------------
# skills


def skills_configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("name", nargs="?", metavar="NAME", help="one skill to describe")


def skills_main(args: argparse.Namespace) -> int:
    """List the registered skills (name, doc, params, ports) or describe one."""
    from routing.tree.registry import load_skills

    reg = load_skills()
    if args.name:
        cls = reg.get(args.name)
        if cls is None:
            raise ConfigError(f"unknown skill {args.name!r}; {choices(reg)}")
        print(cls.SPEC.describe())
        return 0
    if not reg:
        print("no skills registered (the skills package registers none yet)")
        return 0
    for _name, cls in reg.items():
        print(cls.SPEC.describe())
        print()
    return 0


# --------------------------------------------------------------------------------------
# export


def export_configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="YAML tree file")
    parser.add_argument("--out", type=Path, default=None, help="XML file (default: stdout)")
    _include_root_option(parser)


def export_main(args: argparse.Namespace) -> int:
    """Write the tree as BT.CPP-style XML (py_trees' XML parser reads it back)."""
    from routing.tree.loader import load_tree
    from routing.tree.xml_export import to_xml

    if args.out is not None:
        prepare_out_file(args.out)
    text = to_xml(load_tree(args.file, include_roots_extra=args.include_root))
    _emit(text, args.out)
    return 0


# --------------------------------------------------------------------------------------
# bench tree


def bench_tree_configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--nodes", type=int, default=10_000, metavar="N",
                        help="leaves of the generated tree (default 10000)")
    parser.add_argument("--width", type=int, default=0, metavar="W",
                        help="unnamed leaves per sequence (default: all under one sequence)")
    parser.add_argument("--repeat", type=int, default=3, help="validations timed (default 3)")


def bench_tree(n_leaves: int, width: int = 0, repeat: int = 3) -> dict:
    """Time :func:`load_tree` (read, validate, build) on a generated tree of ``n_leaves``
    unnamed Wait/Counter leaves, ``width`` per sequence (0: one sequence); seconds."""
    import tempfile

    from routing.tree.loader import load_tree
    from routing.tree.registry import load_skills

    if n_leaves < 1 or repeat < 1 or width < 0:
        raise ConfigError("bench tree: --nodes and --repeat must be >= 1, --width >= 0")
    reg = load_skills()
    leaf = "Counter" if "Counter" in reg else ("Wait" if "Wait" in reg else None)
    if leaf is None:
        raise ConfigError(f"bench tree: needs the skill Wait (or Counter); {choices(reg)}")
    width = width or n_leaves
    lines = ["tree:", "  sequence:"]
    left = n_leaves
    while left > 0:
        k = min(width, left)
        if width == n_leaves:
            lines += [f"    - skill: {leaf}"] * k
        else:
            lines.append("    - sequence:")
            lines += [f"        - skill: {leaf}"] * k
        left -= k
    times = []
    cpu = []
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench_tree.yaml"
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        for _ in range(repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            tf = load_tree(path)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        n_nodes = sum(1 for _ in tf.root.iterate())
        size = path.stat().st_size
    return {"nodes": n_nodes, "leaves": n_leaves, "width": width, "file_bytes": size,
            "best_s": min(times), "median_s": sorted(times)[len(times) // 2],
            "cpu_best_s": min(cpu), "repeat": repeat}


def bench_tree_main(args: argparse.Namespace) -> int:
    """Print the validation time of a generated tree."""
    r = bench_tree(args.nodes, args.width, args.repeat)
    print(f"tree of {r['nodes']} nodes ({r['leaves']} unnamed leaves, {r['width']} per sequence, "
          f"{r['file_bytes']} bytes) validated in {r['median_s']:.3f} s median, "
          f"{r['best_s']:.3f} s best of {r['repeat']}; CPU time {r['cpu_best_s']:.3f} s best "
          "(less sensitive to other processes' load)")
    return 0


# --------------------------------------------------------------------------------------
# run


def run_configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", metavar="FILE", help="YAML tree file")
    parser.add_argument("--backend", default="sim", help="sim (default) or hardware")
    parser.add_argument("--seed", type=int, default=0, help="random seed of the episode (0)")
    parser.add_argument("--out", type=Path, default=None,
                        help="output folder for result.json, ticks.jsonl and samples.jsonl "
                             "(default: runs/<tree>-<time>); must be new or empty unless "
                             "--overwrite")
    parser.add_argument("--overwrite", action="store_true",
                        help="allow --out to be an existing non-empty folder (files replaced)")
    parser.add_argument("--viewer", action="store_true", help="open the MuJoCo viewer (sim)")
    parser.add_argument("--video", type=Path, default=None, metavar="OUT.mp4",
                        help="record an mp4 with MuJoCo's offscreen renderer (sim); H.264 "
                             "with the video extra (imageio-ffmpeg)")
    parser.add_argument("--realtime", action="store_true", help="pace the sim to real time")
    parser.add_argument("--max-time", type=float, default=None, metavar="S",
                        help="time limit in backend seconds (default: run.max_time_s or 120)")
    parser.add_argument("--tactile", default="on",
                        help="on (default) or off: flat tactile frames for every skill (sim; "
                             "as routing sweep --tactile off)")
    parser.add_argument("--nominal", action="store_true",
                        help="ignore the file's randomize: section (its own scene and data)")
    parser.add_argument("--hardware-config", type=Path, default=None, metavar="FILE",
                        help="hardware description file (hardware backend; default: "
                             "$ROUTING_HARDWARE_CONFIG)")
    _include_root_option(parser)
    # watching a run and looking at it afterwards
    parser.add_argument("--quiet", action="store_true",
                        help="no live status line (it is shown only on a terminal anyway)")
    parser.add_argument("--camera", default=None, metavar="NAME",
                        help="named camera of the scene for --video (sim: hand (default), "
                             "work, overview, top)")
    parser.add_argument("--video-tactile", action="store_true",
                        help="inset the two tactile images into the --video frames")
    parser.add_argument("--sample-rate", type=float, default=10.0, metavar="HZ",
                        help="rate of samples.jsonl in backend time (default 10 Hz; 0: none)")
    parser.add_argument("--rerun", type=Path, default=None, metavar="FILE.rrd",
                        help="also log the run to a Rerun recording (needs the rerun extra)")


def run_main(args: argparse.Namespace) -> int:
    """Run the tree; print a live status line and a summary. Exit 0 on success, 1 if not
    successful, 130 when interrupted."""
    from routing.backend import BACKEND_FACTORIES
    from routing.tree.loader import load_tree
    from routing.tree.runner import RunConfig, run_tree, summary_text

    if args.backend not in BACKEND_FACTORIES:
        raise ConfigError(f"--backend: unknown backend {args.backend!r}; "
                          f"{choices(BACKEND_FACTORIES)}")
    if args.max_time is not None and not (math.isfinite(args.max_time) and args.max_time > 0):
        raise ConfigError(f"--max-time must be a finite number of seconds > 0, got "
                          f"{args.max_time}")
    if args.hardware_config is not None and args.backend != "hardware":
        raise ConfigError("--hardware-config is only for --backend hardware")
    if args.video is not None and args.video.suffix.lower() != ".mp4":
        raise ConfigError(f"--video: expected a .mp4 path, got {str(args.video)!r}")
    _check_watch_options(args)
    tactile = getattr(args, "tactile", "on")
    if tactile not in ("on", "off"):
        raise ConfigError(f"--tactile: {tactile!r}; valid: on, off")
    if tactile == "off" and args.backend == "hardware":
        raise ConfigError("--tactile off is for simulated backends (flat sensor frames)")
    out = args.out
    if out is None:
        out = Path("runs") / f"{Path(args.file).stem}-{time.strftime('%Y%m%d-%H%M%S')}"
    prepare_out_dir(out, overwrite=args.overwrite)
    if args.video is not None:
        prepare_out_file(args.video)
    if args.rerun is not None:
        prepare_out_file(args.rerun)
    if (args.video is not None and "MUJOCO_GL" not in os.environ and "mujoco" not in sys.modules
            and not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY")):
        os.environ["MUJOCO_GL"] = "egl"  # offscreen rendering on CPU (Mesa EGL), no display
    # the seed also samples randomize: (episode N of `routing sweep`), unless --nominal
    tf = load_tree(args.file, include_roots_extra=args.include_root,
                   seed=None if getattr(args, "nominal", False) else args.seed)
    cfg = RunConfig(backend=args.backend, seed=args.seed, out_dir=out, viewer=args.viewer,
                    video=args.video, realtime=args.realtime, max_time_s=args.max_time,
                    status_stream=None if args.quiet else sys.stderr,
                    hardware_config=args.hardware_config, camera=args.camera,
                    video_tactile=args.video_tactile, sample_rate_hz=args.sample_rate,
                    rerun=args.rerun,
                    backend_options={"tactile": "placeholder"} if tactile == "off" else None)
    result = run_tree(tf, cfg)
    print(summary_text(result))
    print(f"  results in {out}/: result.json, ticks.jsonl"
          f"{', samples.jsonl' if result.get('samples', {}).get('lines') else ''}"
          f" (routing plot {out} draws them)")
    if result["status"] == "INTERRUPTED":
        return 130
    return 0 if result["success"] else 1


def _check_watch_options(args: argparse.Namespace) -> None:
    """--camera, --video-tactile, --sample-rate and --rerun, checked before anything runs."""
    if args.camera is not None and args.video is None:
        raise ConfigError("--camera selects the camera of --video; give --video OUT.mp4 too")
    if args.video_tactile and args.video is None:
        raise ConfigError("--video-tactile needs --video OUT.mp4")
    if not (args.sample_rate >= 0 and args.sample_rate <= 1000):
        raise ConfigError(f"--sample-rate must be 0 (no samples) .. 1000 Hz, got {args.sample_rate}")
    if args.rerun is not None:
        from routing.tree.rerun_log import rerun_available

        if args.rerun.suffix.lower() != ".rrd":
            raise ConfigError(f"--rerun: expected a .rrd path, got {str(args.rerun)!r}")
        if not rerun_available():
            raise ConfigError("--rerun needs the rerun-sdk package: pip install "
                              "'dlo-routing[rerun]'")
