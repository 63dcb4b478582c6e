"""The ``kickocp`` command: a thin layer over the Python API.

Exit codes: 0 solved (or simulated), 1 the solver (or a simulation step) failed (its partial result is still written, labelled
"failed"; a failed planar solve behind ``--init torus`` leaves nothing to write and is one line), 2 bad input (config, flags, files), reported in one line without a traceback. Bad input is
a ConfigError (raised by the config, the kicks, the indirect method's refusals) or a check here; any
other exception is a bug in kickocp and keeps its traceback.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line and exit code 2, like every other bad input
        self.exit(EXIT_BAD_INPUT, f"kickocp: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    from .schema import METHODS
    parser = _Parser(prog="kickocp", description="Optimal control of a kicking leg on Lie groups.")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)

    solve = sub.add_parser("solve", help="solve a kick (direct transcription, or direct then indirect shooting)")
    solve.add_argument("--config", required=True, help="TOML config file (see configs/)")
    solve.add_argument("--out", default=None, help="result folder, replaced whole (default: results/<config name>-<what ran>-<hash>; "
                       "results/<config name> then links to the run of the config as written)")
    solve.add_argument("--method", choices=METHODS,
                       help="transcription, or indirect (direct solve, then Pontryagin shooting) (overrides method.name)")
    solve.add_argument("--N", type=int, help="number of intervals (overrides method.N)")
    solve.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                       help="override any config key with a TOML value, e.g. --set cost.a=2.0 (repeatable)")
    solve.add_argument("--init", metavar="RESULT_DIR|torus",
                       help="start from a saved result (any N or method), or 'torus': the planar optimum "
                            "mapped onto the group (thesis Eq. 3.1; roundhouse kick only)")
    solve.add_argument("--starts", type=int, metavar="K",
                       help="roundhouse kick: solve from K deterministic starts, keep the best, "
                            "list the distinct optima in summary.json (local_optima)")
    solve.add_argument("--workers", type=int, metavar="W",
                       help="athlete kicks: the start strategy's independent starts on W Dask worker processes "
                            "(the same result as without)")
    solve.add_argument("--scheduler", default="", metavar="ADDRESS",
                       help="the athlete start strategy's starts on the workers of this running Dask scheduler "
                            "(instead of a local cluster of --workers)")
    solve.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    solve.add_argument("--plot", action="store_true", help="then write the figures to <out>/figures/")
    solve.add_argument("--animate", action="store_true", help="then play the result in a live meshcat viewer")

    simulate = sub.add_parser("simulate", help="integrate the leg forward under zero, constant or replayed torques")
    simulate.add_argument("--config", required=True, help="TOML config file with a [simulate] section")
    simulate.add_argument("--out", default=None, help="result folder, replaced whole (default: results/<config name>-<integrator>-<hash>; "
                          "results/<config name> then links to the run of the config as written)")
    simulate.add_argument("--controls", metavar="RESULT_DIR",
                          help="replay the torques of a solved result (its model, start and horizon too)")
    simulate.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                          help="override any config key, e.g. --set simulate.integrator=rk4 (repeatable)")
    simulate.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")

    from .studies.cli import add_sweep_parser

    add_sweep_parser(sub)

    replan = sub.add_parser("replan", help="re-plan an athlete kick in closed loop at a moving target (docs/replan.md)")
    replan.add_argument("--config", required=True, help="TOML config with a [replan] section (configs/replan_*.toml)")
    replan.add_argument("--out", default=None, help="folder for replan.json, trajectory.npz, plans.npz, replan.png "
                        "(default: results/<config name>)")
    replan.add_argument("--runs", type=int, help="seeded target paths to run as a study (overrides replan.runs)")
    replan.add_argument("--workers", type=int, help="study worker processes (overrides replan.workers)")
    replan.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                        help="override any config key, e.g. --set replan.period=0.01 (repeatable)")
    replan.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")

    animate = sub.add_parser("animate", help="play a result in the browser (meshcat), live or as one HTML file")
    animate.add_argument("result", metavar="RESULT_DIR", help="folder written by kickocp solve")
    animate.add_argument("--speed", type=float, default=1.0, help="playback speed (0.5 = half speed)")
    animate.add_argument("--html", metavar="FILE", help="write a self-contained offline page instead of serving")

    export = sub.add_parser("export", help="write a result as an OpenSim model and motion (docs/opensim.md)")
    export.add_argument("result", metavar="RESULT_DIR", help="folder written by kickocp solve")
    export.add_argument("--opensim", required=True, metavar="DIR", help="folder for leg.osim, kinematics.mot, "
                        "controls.sto, markers.trc")
    export.add_argument("--step", type=float, help="largest sample spacing (default 0.002, finer for "
                        "kicks shorter than 2: at least 1000 samples)")
    export.add_argument("--hip-joint", choices=["gimbal", "ball"], default="gimbal",
                        help="roundhouse hip as a CustomJoint of X-Y-Z rotations (default; OpenSim's inverse "
                             "dynamics works on it) or a BallJoint")
    export.add_argument("--samples", choices=["replay", "result"], default="replay",
                        help="the motion: the solved torques integrated on a fine grid (default; saved with the result, "
                             "else the model is rebuilt), or the result's own samples")

    plot = sub.add_parser("plot", help="thesis chapter 3 figures of one or more results, or a study's curve or heat map")
    plot.add_argument("results", metavar="RESULT_DIR", nargs="+", help="folders written by kickocp solve (or one by kickocp sweep)")
    plot.add_argument("--out", help="figure folder (default: <first RESULT_DIR>/figures)")
    plot.add_argument("--format", default="png", help="comma-separated: png,pdf,svg (default png)")
    plot.add_argument("--overlay", action="store_true", help="also overlay all planar results on one torus (Fig. 3.3)")
    plot.add_argument("--dpi", type=float, help="resolution of PNG output (default 150)")
    return parser


def _resolve_config(args):
    """The run spec of ``--config`` with ``--set``, ``--method`` and ``--N``: the one place the
    command line's config is parsed and checked (kickocp.config.load_spec); every layer below
    takes the spec. The file is read once: the default folder compares with it as written."""
    from .config import load_spec

    overrides = list(args.set)
    if getattr(args, "method", None):
        overrides.append(f"method.name={args.method}")
    if getattr(args, "N", None) is not None:
        overrides.append(f"method.N={args.N}")
    spec, args.config_as_written = load_spec(args.config, overrides)
    return spec


def _load_result(path, flag):
    from .result import load

    def upgrade(result):  # a result of the previous layout: its config parsed here (CasADi then)
        from .legacy import upgrade

        return upgrade(result)

    try:
        return load(path, upgrade)
    except (FileNotFoundError, KeyError, ValueError, OSError) as exc:
        raise _BadInput(f"cannot use {flag} {path}: {exc}") from None


def _save(result, args, cfg, tag: str, extras: dict) -> Path:
    """Write to ``--out``, or to the run's own default folder (kickocp.folders: named by what ran,
    never shared by runs that differ); print where."""
    from .folders import default_folder, point
    from .report import summary_text, written_line

    out, alias = (Path(args.out), None) if args.out else default_folder(args.config, cfg, tag, extras,
                                                                                    args.config_as_written)
    # A repeated run replaces its folder whole: figures `kickocp plot` drew there go with it.
    had_figures = (out / "figures").is_dir() and not getattr(args, "plot", False)
    try:
        result.save(out)
    except OSError as exc:
        raise _BadInput(f"cannot write the result to {out}: {exc}") from None
    pointed = alias is not None and point(alias, out)
    if not args.quiet:
        print(summary_text(result))
        print(written_line(out, alias, pointed))
        if had_figures:
            print(f"  replaced {out}/ whole: the figures/ drawn there for the earlier result are removed"
                  f" (kickocp plot {out} draws them again)")
    return out


def _refuse_link_as_out(args) -> None:
    """``--out`` naming a ``results/<config>`` link (kickocp.folders): writing there would replace
    the link with a folder that the next plain solve silently replaces again. Refused."""
    if args.out and Path(args.out).is_symlink():
        raise _BadInput(f"--out {args.out} is a link to the latest plain run ({os.readlink(args.out)}), kept up to date by "
                        "kickocp: drop --out (the run gets its own folder and the link follows) or name another folder")


def _solve(args) -> int:
    from .methods import solve

    _refuse_link_as_out(args)
    cfg = _resolve_config(args)
    init = _load_result(args.init, "--init") if args.init and args.init != "torus" else None
    if init is not None and init.summary.get("problem") != cfg.problem:
        hint = " (from the planar optimum: --init torus)" if cfg.problem == "roundhouse_kick" else ""
        raise _BadInput(f"cannot use --init {args.init}: it is a {init.summary.get('problem')} result, the config "
                        f"solves {cfg.problem}{hint}")
    special = args.starts is not None or args.init == "torus"
    progress = not args.quiet and sys.stderr.isatty()
    if args.workers is not None or args.scheduler:
        result = _solve_on_workers(args, cfg, special or init is not None, progress)
    else:
        result = _solve_roundhouse_starts(args, cfg) if special else solve(cfg, init=init, progress=progress)
    from .folders import solve_tag, trajectory_digest

    extras = {"init": "torus" if args.init == "torus" else trajectory_digest(init)} if args.init else {}
    if args.starts is not None:
        extras["starts"] = args.starts
    out = _save(result, args, cfg, solve_tag(cfg, args.init, args.starts), extras)
    if args.plot:
        _write_figures([result], [out.name], out / "figures", ["png"], False, args.quiet)
    if args.animate:
        _serve(result, 1.0)
    return EXIT_OK if result.solved else EXIT_FAILED


def _simulate(args) -> int:
    from .simulate import run

    _refuse_link_as_out(args)
    cfg = _resolve_config(args)
    controls = _load_result(args.controls, "--controls") if args.controls else None
    # The replayed result's own run spec (its model, start, horizon), checked here at the edge.
    from .config import build_spec

    controls_spec = build_spec(controls.config) if controls is not None else None
    result = run(cfg, controls, controls_source=args.controls or "a result", controls_spec=controls_spec)
    from .folders import simulate_tag, trajectory_digest
    from .replay import defer

    defer(result)  # what kickocp export reads, written with it (kickocp.replay)

    extras = {"controls": trajectory_digest(controls)} if controls is not None else {}
    _save(result, args, cfg, simulate_tag(cfg, controls is not None), extras)
    return EXIT_OK if result.status == "simulated" else EXIT_FAILED


# What animate and plot read from a result folder (kickocp.viz works from these alone).
_VIEW_ARRAYS = ("t", "state", "state_names", "control", "t_control", "control_names", "hamiltonian",
                "knee_position", "foot_position")


def _load_view(directory):
    result = _load_result(directory, "result")
    missing = [name for name in _VIEW_ARRAYS if name not in result.arrays]
    if missing:
        raise _BadInput(f"result {directory} lacks {', '.join(missing)} (written by an older kickocp?)")
    import numpy as np

    spoiled = [name for name in _VIEW_ARRAYS if result[name].dtype.kind == "f" and not np.all(np.isfinite(result[name]))]
    if spoiled:  # a diverged iterate: nothing to draw (matplotlib cannot scale axes to NaN)
        raise _BadInput(f"result {directory} has non-finite values in {', '.join(spoiled)}: nothing to show")
    return result


def _serve(result, speed):
    from .viz.animation import serve

    try:
        serve(result, speed)
    except KeyboardInterrupt:
        print("kickocp: viewer stopped", file=sys.stderr)


def _animate(args) -> int:
    if not 0 < args.speed < math.inf:
        raise _BadInput(f"--speed must be positive and finite (got {args.speed})")
    result = _load_view(args.result)
    if args.html:
        from .viz.animation import export_html

        try:
            path = export_html(result, args.html, args.speed)
        except OSError as exc:
            raise _BadInput(f"cannot write {args.html}: {exc}") from None
        print(f"written {path} ({path.stat().st_size / 1e6:.2f} MB, plays offline)")
    else:
        _serve(result, args.speed)
    return EXIT_OK


def _write_figures(results, names, out, formats, overlay, quiet=False, dpi=None):
    from .viz.figures import plot_results

    announce = (lambda msg: None) if quiet else print
    written = plot_results(results, names, out, formats, overlay, announce=announce, dpi=dpi)
    if not quiet:
        print(f"{len(written)} figure file{'' if len(written) == 1 else 's'} written to {out}/")
    return written


MAX_DPI = 1200  # print resolution; far above it a figure outgrows memory (Agg allocates width x height)


def _plot(args) -> int:
    from .viz.figures import FORMATS

    formats = [f.strip() for f in args.format.split(",") if f.strip()]
    unknown = [f for f in formats if f not in FORMATS]
    if unknown or not formats:
        raise _BadInput(f"--format: unknown {', '.join(unknown) or '(empty)'} (known: {', '.join(FORMATS)})")
    if len(args.results) == 1 and (Path(args.results[0]) / "study.json").is_file():
        from .studies.cli import plot_study

        return plot_study(args, formats)
    results = [_load_view(d) for d in args.results]
    names = [Path(os.path.abspath(d)).name for d in args.results]  # a link's own name: results/<config stem>
    out = Path(args.out) if args.out else Path(args.results[0]) / "figures"
    if args.dpi is not None and not 0 < args.dpi <= MAX_DPI:
        raise _BadInput(f"--dpi must be positive and at most {MAX_DPI} (got {args.dpi})")
    try:
        _write_figures(results, names, out, formats, args.overlay, dpi=args.dpi)
    except OSError as exc:
        raise _BadInput(f"cannot write figures to {out}: {exc}") from None
    return EXIT_OK


def _export(args) -> int:
    if args.step is not None and not 0 < args.step < math.inf:
        raise _BadInput(f"--step must be positive and finite (got {args.step})")
    from .export import to_opensim

    try:
        written = to_opensim(_load_result(args.result, "result"), args.opensim, args.step, args.hip_joint, args.samples)
    except OSError as exc:
        raise _BadInput(f"cannot write to {args.opensim}: {exc}") from None
    motion = written.motion
    print(f"written {', '.join(p.name for p in written.files.values())} to {Path(args.opensim)}/ "
          f"({len(motion.t)} samples every {motion.t[1] - motion.t[0]:.4g}, t in [0, {motion.t[-1]:.6g}])")
    return EXIT_OK


def _sweep(args) -> int:
    from .studies.cli import run_sweep

    return run_sweep(args, _resolve_config(args))


def _solve_on_workers(args, cfg, started: bool, progress: bool):
    """``--workers``: the start strategy's starts as Dask tasks (kickocp.studies.parallel_starts)."""
    from .methods import start_strategy
    from .schema import DIRECT_METHODS

    flag = "--workers" if args.workers is not None else "--scheduler"
    if args.workers is not None and args.workers < 1:
        raise _BadInput(f"--workers {args.workers}: give at least 1 worker process")
    if started:
        raise _BadInput(f"{flag} runs the default start strategy's starts; it does not combine with --init or --starts")
    if cfg.method.name not in DIRECT_METHODS:
        raise _BadInput(f"{flag}: the start strategy runs with the direct methods ({', '.join(DIRECT_METHODS)}), "
                        f"not method {cfg.method.name}")
    if start_strategy(cfg) is None:
        raise _BadInput(f"{flag}: {cfg.problem} as configured is one solve from one start, nothing to run on "
                        "workers (the athlete kicks' default start strategy runs there: configs/athlete_*.toml)")
    from .studies.parallel_starts import solve_on_workers

    return solve_on_workers(cfg, workers=args.workers or 0, scheduler=args.scheduler, progress=progress)


def _solve_roundhouse_starts(args, cfg):
    """``--init torus`` and ``--starts K``: guesses that only the roundhouse kick has."""
    from .methods import solve
    from .report import start_line
    from .starts import GuessFailed, multistart, torus_guess

    if cfg.problem != "roundhouse_kick":
        raise _BadInput("--init torus and --starts apply to the roundhouse kick only")
    if args.starts is not None and args.init is not None:
        raise _BadInput("--starts chooses its own initial guesses; drop --init")
    if args.starts is not None and args.starts < 1:
        raise _BadInput(f"--starts must be at least 1 (got {args.starts})")
    try:
        if args.starts is not None:
            return multistart(cfg, args.starts, log=None if args.quiet else lambda name, r: print(start_line(name, r)))
        guess, _ = torus_guess(cfg)
    except GuessFailed as exc:
        raise _SolverFailed(f"{exc}; nothing written (solve it alone: kickocp solve --config "
                            "configs/planar_front_kick.toml with this config's model, cost and method)") from None
    return solve(cfg, guess=guess)


def _replan(args) -> int:
    from .config import apply_override, load_config
    from .replan.cli import run_command

    cfg = load_config(args.config)
    for assignment in args.set:
        cfg = apply_override(cfg, assignment)
    try:
        return run_command(cfg, args.config, args.out, args.runs, args.workers, args.quiet)
    except RuntimeError as exc:  # the offline plan failed (SetupFailed): nothing to re-plan from
        if type(exc).__name__ != "SetupFailed":
            raise
        raise _SolverFailed(str(exc)) from None


class _BadInput(Exception):
    """Bad input found by the CLI itself: one line, exit 2."""


class _SolverFailed(Exception):
    """A solve failed before there was a result to write: one line, exit 1."""


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if args.version:
        from ._version import __version__

        print(f"kickocp {__version__}")
        return EXIT_OK
    if args.command is None:
        _parser().print_help()
        return EXIT_BAD_INPUT
    from .schema import ConfigError  # not .config: plot and animate never load the problem families

    try:
        __import__("kickocp.threads").threads.limit_process()  # BLAS on KICKOCP_BLAS_THREADS (default 1)
        return {"solve": _solve, "sweep": _sweep, "simulate": _simulate, "animate": _animate, "plot": _plot,
                "export": _export, "replan": _replan}[args.command](args)
    except (ConfigError, _BadInput) as exc:  # bad input only: any other error is a bug and shows its traceback
        print(f"kickocp: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except _SolverFailed as exc:
        print(f"kickocp: failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt:
        print("kickocp: interrupted", file=sys.stderr)
        return 130


# Commands that leave nothing running when main returns: their process ends without the
# interpreter's teardown (freeing every CasADi function, Ipopt and MUMPS instance one by one:
# about 40 ms of a ~0.5 s `kickocp solve`, measured). Their files are written, closed and on disk
# by then (kickocp.result); only the standard streams need flushing. Not sweep or replan (their
# worker pools), nor --animate (a viewer server).
QUICK_EXIT = ("solve", "simulate", "export")
# Their objects are freed by reference counting as they go; the cyclic collector, run every 700
# new objects by default, only walks the NLP's, the model's and the imports' objects again and
# again (a planar `kickocp solve`: 66 collections, ~17 ms of CPU on a busy machine). Every 50000
# it runs still, bounding what a long multi-start run keeps; a planar solve never reaches it.
QUICK_GC_THRESHOLD = 50_000


def run(argv=None) -> None:
    """The ``kickocp`` command's process entry (``python -m kickocp``, the console script):
    :func:`main`, then the process's exit."""
    argv = sys.argv[1:] if argv is None else list(argv)
    command = next((a for a in argv if not a.startswith("-")), None)
    quick = command in QUICK_EXIT and "--animate" not in argv
    if quick:
        import gc

        gc.set_threshold(QUICK_GC_THRESHOLD, *gc.get_threshold()[1:])
    code = main(argv)
    if quick:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    run()
