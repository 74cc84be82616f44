"""``routing experiment NAME`` (wired in routing/cli.py): the paper's experiments on the sweep
engines (routing.sweep: local process pool or Ray).

NAME: ``table1`` (Sec. IV-C-1, sim/experiments/table1.py), ``shape`` (IV-B), ``dlos``
(IV-C-2), ``speeds`` (IV-C-3), ``lifted`` (IV-C-4, tactile on / off), ``routing`` (Fig. 10)
(sim/experiments/paper.py), the diagnostics ``shape_curved``, ``dlos_straight`` and
``lifted_presets``, or
``all`` (table1 and the five paper experiments, each in ``--out/NAME/``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from routing.errors import ConfigError, choices

#: routing experiment names -> sim/experiments/paper.py EXPERIMENTS keys
PAPER_NAMES = {"shape": "shape", "dlos": "dlos", "speeds": "speeds", "lifted": "lifted",
               "routing": "routing", "shape_curved": "shape_curved",
               "dlos_straight": "dlos_straight", "lifted_presets": "lifted_presets"}
NAMES = ("table1", "shape", "dlos", "speeds", "lifted", "routing", "all", "shape_curved",
         "dlos_straight", "lifted_presets")
ALL = ("table1", "shape", "dlos", "speeds", "lifted", "routing")


def experiment_configure(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``routing experiment``."""
    from sim.experiments.table1 import add_arguments

    parser.add_argument("name", metavar="NAME", help=f"one of {', '.join(NAMES)}")
    parser.add_argument("--trials", type=int, default=5, help="trials per cell (seeds 0..N-1; 5)")
    parser.add_argument("--seeds", default=None, help="comma-separated seeds (overrides --trials)")
    parser.add_argument("--workers", type=int, default=1, help="parallel workers (1)")
    parser.add_argument("--engine", default="local", help="local (default) or ray")
    parser.add_argument("--ray-address", default=None, metavar="ADDR",
                        help="a running Ray cluster (default: start Ray locally)")
    parser.add_argument("--out", type=Path, required=True,
                        help="output folder (results.json, table.md, PNG; resumable)")
    group = parser.add_argument_group("table1 options")
    add_arguments(group)  # type: ignore[arg-type]


def experiment_main(args: argparse.Namespace) -> int:
    """Run the experiment(s); 0 when they ran (whatever the successes), 130 on Ctrl-C."""
    from routing.sweep import ENGINES
    from sim.experiments import common, paper, table1

    if args.name not in NAMES:
        raise ConfigError(f"unknown experiment {args.name!r}; {choices(NAMES)}")
    if args.engine not in ENGINES:
        raise ConfigError(f"--engine: unknown engine {args.engine!r}; {choices(ENGINES)}")
    if args.out.exists() and not args.out.is_dir():
        raise ConfigError(f"--out: {args.out} exists and is not a folder")
    seeds = common.parse_seeds(args.seeds, args.trials)
    names = ALL if args.name == "all" else (args.name,)
    nested = args.name == "all"
    if "table1" in names:
        t_args = argparse.Namespace(**vars(args))
        t_args.out = args.out / "table1" if nested else args.out
        rc = table1.run(t_args)
        if rc:
            return rc
    others = [PAPER_NAMES[n] for n in names if n != "table1"]
    if others:
        try:
            paper.run_experiments(others, seeds, args.out, workers=args.workers,
                                  engine=args.engine, ray_address=args.ray_address,
                                  per_experiment_dirs=nested)
        except KeyboardInterrupt:
            print("routing experiment: interrupted; finished trials kept (run again to resume)")
            return 130
    print(f"results in {args.out}")
    return 0
