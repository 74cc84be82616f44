"""The ``routing`` command line.

Each command lives in its own module, imported only when the command runs, so that
``routing --help`` is fast and a missing optional dependency only affects its command.
A command module provides ``configure(parser)`` and ``main(args) -> int``; several
commands may share a module through a name prefix (``<prefix>_configure``/``<prefix>_main``).

The command line is part of the application layer (with ``routing/app``): the only place,
with it, that names ``sim``, the hardware backend and ``skills``. :func:`main` wires the core
to them first (:func:`routing.app.compose`).

Errors a user can cause (:class:`routing.errors.RoutingError`) are printed as one message
and exit with status 2; anything else is reported as an internal error with a hint to
re-run with ``--debug`` for the traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from routing.app import compose
from routing.errors import RoutingError

# command path -> (module, function prefix, one-line help)
COMMANDS: dict[tuple[str, ...], tuple[str, str, str]] = {
    ("run",): ("routing.tree.commands", "run", "run a YAML tree on a backend"),
    ("validate",): ("routing.tree.commands", "validate", "check YAML trees before running"),
    ("show",): ("routing.tree.commands", "show", "draw a tree (ascii, dot or png)"),
    ("skills",): ("routing.tree.commands", "skills", "list registered skills and their ports"),
    ("export",): ("routing.tree.commands", "export", "export a tree to BT.CPP-style XML"),
    ("plot",): ("routing.tree.plots", "plot", "draw the PNGs of a run folder (angle, force, ...)"),
    ("sim", "view"): ("sim.commands", "view", "open the MuJoCo viewer on a scene"),
    ("sim", "snapshot"): ("sim.commands", "snapshot", "render a PNG of a scene or tree file"),
    ("tactile", "replay"): ("routing.tactile.commands", "replay", "estimate DLO poses on a sequence"),
    ("tactile", "record"): ("sim.commands", "record", "record a simulated GelSight sequence"),
    ("bench", "ik"): ("routing.ik.bench", "bench", "time the IK solvers on the paper's two IK experiments"),
    ("bench", "tactile"): ("routing.tactile.commands", "bench", "time the tactile estimator"),
    ("bench", "tactile-sim"): ("sim.commands", "bench_tactile", "time the GelSight simulation"),
    ("bench", "sim"): ("sim.commands", "bench_sim", "time the simulation's real-time factor"),
    ("bench", "tree"): ("routing.tree.commands", "bench_tree", "time the validation of a large tree"),
    ("bench", "episode"): ("sim.episode_bench", "bench_episode",
                           "split one episode's wall time (physics, sensors, IK, tree, logs)"),
    # sweeps and the paper's experiments (routing/sweep.py, sim/experiments/)
    ("sweep",): ("routing.sweep", "sweep", "run many randomized episodes of a tree (resumable)"),
    ("experiment",): ("sim.experiments.commands", "experiment",
                      "run one of the paper's experiments on the sweep engines"),
}

# GelSight Mini on the real camera (routing/tactile/gelsight_commands.py)
COMMANDS.update({
    ("gelsight", "calibrate"): ("routing.tactile.gelsight_commands", "calibrate",
                                "calibrate a GelSight Mini's depth from ball-press images"),
    ("gelsight", "record"): ("routing.tactile.gelsight_commands", "record",
                             "record a GelSight Mini sequence in the shared format"),
    ("bench", "gelsight"): ("routing.tactile.gelsight_commands", "bench",
                            "time the GelSight Mini capture + depth + markers per frame"),
})

# LEAP Hand servo bus: EEPROM set-up (never done at run start) and the 90 Hz loop benchmark
COMMANDS.update({
    ("hardware", "configure"): ("routing.hardware.hand_commands", "configure",
                                "write the LEAP Hand servos' EEPROM registers (once per hand)"),
    ("bench", "hand"): ("routing.hardware.hand_commands", "bench",
                        "time the LEAP Hand's 90 Hz sync write + read"),
})

GROUP_HELP = {
    "sim": "simulation tools",
    "tactile": "tactile sensing tools",
    "bench": "benchmarks (speed and memory targets)",
    "hardware": "real-robot tools",
}
GROUP_HELP["gelsight"] = "GelSight Mini camera tools (calibrate, record)"


def _version() -> str:
    """The installed distribution's version (the package's own when not installed)."""
    try:
        from importlib.metadata import PackageNotFoundError, version

        return version("dlo-routing")
    except PackageNotFoundError:
        from routing import __version__

        return __version__


def _quiet_broken_pipe() -> int:
    """The reader of stdout went away (``routing skills | head -1``): stop without a word.

    stdout is pointed at /dev/null so that the interpreter's final flush cannot fail again.
    """
    import os

    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except Exception:  # noqa: BLE001 - e.g. io.UnsupportedOperation of a captured stdout
        pass
    return 141  # 128 + SIGPIPE, as a command killed by the signal


def _lazy_module(module: str):
    return importlib.import_module(module)


def build_parser() -> argparse.ArgumentParser:
    """The full parser; command modules are imported to add their arguments."""
    parser = argparse.ArgumentParser(
        prog="routing",
        description="Cable routing with a dexterous hand and tactile sensing.",
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks of errors")
    parser.add_argument("--version", action="version", version=f"routing {_version()}")
    top = parser.add_subparsers(dest="command", metavar="COMMAND")
    groups: dict[str, argparse._SubParsersAction] = {}
    for path, (module, prefix, help_text) in COMMANDS.items():
        if len(path) == 1:
            sub = top.add_parser(path[0], help=help_text, description=help_text)
        else:
            group = path[0]
            if group not in groups:
                gp = top.add_parser(group, help=GROUP_HELP.get(group, group))
                groups[group] = gp.add_subparsers(dest="subcommand", metavar="SUBCOMMAND")
            sub = groups[group].add_parser(path[1], help=help_text, description=help_text)
        sub.set_defaults(_command=(module, prefix, path))
    return parser


def _configure_selected(parser: argparse.ArgumentParser, argv: Sequence[str]) -> None:
    """Add the arguments of the one command named in argv (imports only its module)."""
    words = [a for a in argv if not a.startswith("-")]
    for path, (module, prefix, _) in COMMANDS.items():
        if tuple(words[: len(path)]) == path:
            sub = _find_subparser(parser, path)
            configure = getattr(_lazy_module(module), f"{prefix}_configure")
            configure(sub)
            return


def _find_subparser(parser: argparse.ArgumentParser, path: tuple[str, ...]) -> argparse.ArgumentParser:
    current = parser
    for word in path:
        action = next(a for a in current._actions if isinstance(a, argparse._SubParsersAction))
        current = action.choices[word]
    return current


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``routing`` console script."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    debug = "--debug" in argv
    try:
        _configure_selected(parser, argv)
        args = parser.parse_args(argv)
        if not getattr(args, "_command", None):
            group = getattr(args, "command", None)
            if group in GROUP_HELP:  # e.g. "routing bench": that group's help, not the top's
                _find_subparser(parser, (group,)).print_help()
                return 2
            parser.print_help()
            return 0 if not argv or argv == ["--debug"] else 2
        module, prefix, _ = args._command
        compose()
        run = getattr(_lazy_module(module), f"{prefix}_main")
        code = int(run(args) or 0)
        sys.stdout.flush()  # a closed pipe shows here, not in the interpreter's exit
        return code
    except BrokenPipeError:
        return _quiet_broken_pipe()
    except RoutingError as exc:
        if debug:
            raise
        print(f"routing: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("routing: interrupted", file=sys.stderr)
        return 130
    except ModuleNotFoundError as exc:
        if debug:
            raise
        print(f"routing: error: this command needs the module {exc.name!r}, which is not "
              f"installed or not written yet", file=sys.stderr)
        return 2
    except Exception as exc:  # noqa: BLE001 - last line of defence: no tracebacks for users
        if debug:
            raise
        print(f"routing: internal error: {type(exc).__name__}: {exc} "
              f"(re-run with --debug for the traceback)", file=sys.stderr)
        return 3


if __name__ == "__main__":
    sys.exit(main())
