"""``kickocp sweep`` and ``kickocp plot STUDY_DIR``: the CLI side of kickocp.studies."""

from __future__ import annotations

import sys
from pathlib import Path

from ..schema import ConfigError
from . import table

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
    counts = {kind: sum(table.outcome(r) == kind for r in rows) for kind in ("solved", "infeasible", "failed", "error")}
    not_run = info["points"] - len(rows)
    if not args.quiet:
        why = explain_infeasible(cfg, info["keys"], rows) if counts["infeasible"] else {}
        for line in summary_lines(info, rows, counts, not_run, why):
            print(line)
        print(f"  written to {out}/ (study.csv{', study.parquet' if (out / 'study.parquet').is_file() else ''})")
    if args.plot:
        from .plot import study_figures

        written = study_figures(out)
        if not args.quiet:
            print(f"{_files(len(written))} written to {out / 'figures'}/")
    # A study has done its job when every point ran to a verdict (an infeasible point is one);
    # exit 1 for points that errored or did not run.
    return EXIT_OK if counts["error"] == 0 and not_run == 0 else EXIT_FAILED


def _files(n: int) -> str:
    return f"{n} figure file{'' if n == 1 else 's'}"


def summary_lines(info, rows, counts, not_run, why) -> list[str]:
    """The printed account of a study: every point counted once, by what became of it and how it started."""
    resumed = sum(bool(r.get("resumed")) for r in rows)
    fresh = [r for r in rows if not r.get("resumed")]
    warm = sum(r.get("start") == "warm" for r in fresh)
    retried = sum(str(r.get("start", "")).startswith("retried") for r in fresh)
    cold = len(fresh) - warm - retried
    verdicts = ", ".join(f"{counts[k]} {k}" for k in ("infeasible", "failed", "error") if counts[k])
    lines = [f"study over {', '.join(info['keys'])}: {counts['solved']}/{info['points']} solved"
             + (f", {verdicts}" if verdicts else "") + (f", {not_run} not run" if not_run else "")
             + f" on {info['workers']} workers in {info['elapsed_s']:.2f} s",
             f"  of the {info['points']} points: {resumed} reused from an earlier run of this study (not solved again),"
             f" {len(fresh)} run now: {warm} warm-started from a neighbour's solution, {retried} retried after a"
             f" failed warm start, {cold} from a cold start"]
    for r in rows:
        kind = table.outcome(r)
        if kind == "infeasible":
            lines.append(f"  point {r['index']} infeasible: {why.get(r['index'], r.get('message', ''))}")
        elif kind != "solved":
            lines.append(f"  point {r['index']} {kind}: {r.get('message', '')}")
    return lines


def explain_infeasible(cfg, keys, rows) -> dict[int, str]:
    """Why the infeasible points are: for an athlete kick's time budget (``kick.final_time``), the
    budget against the soonest arrival (its min_time optimum, solved here once). Otherwise Ipopt's word."""
    if list(keys) != ["kick.final_time"] or cfg["problem"] not in ("athlete_front_kick", "athlete_roundhouse_kick"):
        return {}
    from ..athlete_starts import solve_athlete
    from ..config import with_values

    budgets = [_as_range(r["kick.final_time"]) for r in rows]
    widest = [min(float(b[0]) for b in budgets), max(float(b[1]) for b in budgets)]
    soonest = solve_athlete(with_values(cfg, {"kick": {"objective": "min_time", "final_time": widest}}))
    if not soonest.solved:
        return {}
    t_min, out = soonest.final_time, {}
    for r in rows:
        budget = float(_as_range(r["kick.final_time"])[1])
        if table.outcome(r) == "infeasible" and budget < t_min:
            out[r["index"]] = (f"budget t1 <= {budget:.4g} s below the min time {t_min:.4g} s"
                               " (the soonest arrival at the target, min_time)")
    return out


def _as_range(value):
    import json

    return json.loads(value) if isinstance(value, str) else value


def plot_study(args, formats) -> int:
    from .plot import study_figures

    folder = Path(args.results[0])
    out = Path(args.out) if args.out else folder / "figures"
    try:
        written = study_figures(folder, out, formats, args.dpi)
    except (OSError, ValueError, KeyError) as exc:
        raise ConfigError(f"cannot plot study {folder}: {exc}") from None
    print(f"{_files(len(written))} written to {out}/")
    return EXIT_OK
