"""``kickocp sweep`` and ``kickocp plot STUDY_DIR``: the CLI side of kickocp.studies."""

from __future__ import annotations

import sys
from pathlib import Path

from ..schema import ConfigError

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


def add_sweep_parser(sub) -> None:
    """The ``kickocp sweep`` subcommand's arguments (kickocp.cli adds it)."""
    sweep = sub.add_parser("sweep", help="a study: solve a grid of configs on Dask, continuation from neighbours")
    sweep.add_argument("--config", required=True, help="TOML config file (a [sweep] section may define the grid)")
    sweep.add_argument("--vary", action="append", default=[], metavar="SECTION.KEY=VALUES",
                       help="an axis of the grid: lo:hi:n (n values) or v1,v2,... e.g. --vary cost.a=0.5:2.0:16 (repeatable)")
    sweep.add_argument("--out", default=None, help="study folder (default: results/<config name>-study)")
    sweep.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                       help="override any config key of every point, e.g. --set method.N=40 (repeatable)")
    sweep.add_argument("--workers", type=int, help="worker processes of the local Dask cluster (default: one per core)")
    sweep.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="run on this running Dask scheduler instead")
    sweep.add_argument("--starts", type=int, metavar="K", help="roundhouse kick: solve each point from K deterministic starts")
    sweep.add_argument("--seed", type=int, help="seed of the starts (default 0)")
    sweep.add_argument("--roots", type=int, help="cold-solved roots of the continuation forest (default: one per 8 points)")
    sweep.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    sweep.add_argument("--plot", action="store_true", help="then draw the study's figure to <out>/figures/")


def run_sweep(args, cfg) -> int:
    from .engine import sweep
    from .grid import parse_vary

    for name in ("workers", "starts", "seed", "roots"):
        value = getattr(args, name)
        if value is not None and value < (1 if name == "workers" else 0):
            raise ConfigError(f"--{name} must be at least {1 if name == 'workers' else 0} (got {value})")
    if args.scheduler is not None and args.workers is not None:
        raise ConfigError("--workers sizes a local cluster; with --scheduler the cluster has its own workers")
    vary = parse_vary(args.vary, cfg["problem"]) if args.vary else None
    out = Path(args.out) if args.out else Path("results") / f"{Path(args.config).stem}-study"
    show = not args.quiet and sys.stderr.isatty()
    study = sweep(cfg, vary, out, workers=args.workers, scheduler=args.scheduler, starts=args.starts,
                  seed=args.seed, roots=args.roots, progress=show)
    info, rows = study.info, study.rows
    solved = sum(r["status"] == "solved" for r in rows)
    if not args.quiet:
        resumed = sum(bool(r.get("resumed")) for r in rows)
        warm = sum(r.get("start") == "warm" for r in rows)
        retried = sum(r.get("start") == "retried cold" for r in rows)
        print(f"study over {', '.join(info['keys'])}: {solved}/{info['points']} solved"
              f" ({warm} warm from a neighbour, {retried} retried cold, {resumed} from an earlier run)"
              f" on {info['workers']} workers in {info['elapsed_s']:.2f} s")
        for r in rows:
            if r["status"] != "solved":
                print(f"  point {r['index']} {r['status']}: {r.get('message', '')}")
        print(f"  written to {out}/ (study.csv{', study.parquet' if (out / 'study.parquet').is_file() else ''})")
    if args.plot:
        from .plot import study_figures

        written = study_figures(out)
        if not args.quiet:
            print(f"{len(written)} figure files written to {out / 'figures'}/")
    return EXIT_OK if solved == info["points"] else EXIT_FAILED


def plot_study(args, formats) -> int:
    from .plot import study_figures

    folder = Path(args.results[0])
    out = Path(args.out) if args.out else folder / "figures"
    try:
        written = study_figures(folder, out, formats, args.dpi)
    except (OSError, ValueError, KeyError) as exc:
        raise ConfigError(f"cannot plot study {folder}: {exc}") from None
    print(f"{len(written)} figure files written to {out}/")
    return EXIT_OK
