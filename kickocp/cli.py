"""The ``kickocp`` command: a thin layer over the Python API.

Exit codes: 0 solved, 1 the solver failed (its partial result is still written, labelled
"failed"), 2 bad input (config, flags, files), reported in one line without a traceback.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line and exit code 2, like every other bad input
        self.exit(EXIT_BAD_INPUT, f"kickocp: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="kickocp", description="Optimal control of a kicking leg on Lie groups.")
    parser.add_argument("--version", action="store_true", help="print the version and exit")
    sub = parser.add_subparsers(dest="command", parser_class=_Parser)

    solve = sub.add_parser("solve", help="solve a kick by the direct method")
    solve.add_argument("--config", required=True, help="TOML config file (see configs/)")
    solve.add_argument("--out", default=None, help="result folder (default: results/<config name>)")
    solve.add_argument("--method", choices=["collocation", "ms", "indirect"],
                       help="transcription, or indirect (direct solve, then Pontryagin shooting) (overrides method.name)")
    solve.add_argument("--N", type=int, help="number of intervals (overrides method.N)")
    solve.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                       help="override any config key with a TOML value, e.g. --set cost.a=2.0 (repeatable)")
    solve.add_argument("--init", metavar="RESULT_DIR", help="start from a saved result (any N or method)")
    solve.add_argument("-q", "--quiet", action="store_true", help="print nothing but errors")
    return parser


def _resolve_config(args):
    from .config import apply_override, load_config

    cfg = load_config(args.config)
    overrides = list(args.set)
    if args.method:
        overrides.append(f"method.name={args.method}")
    if args.N is not None:
        overrides.append(f"method.N={args.N}")
    for assignment in overrides:
        cfg = apply_override(cfg, assignment)
    return cfg


def _solve(args) -> int:
    from .result import load
    from .solve import solve

    cfg = _resolve_config(args)
    init = None
    if args.init:
        try:
            init = load(args.init)
        except (FileNotFoundError, KeyError, ValueError) as exc:
            raise _BadInput(f"cannot use --init {args.init}: {exc}") from None
    out = Path(args.out) if args.out else Path("results") / Path(args.config).stem
    result = solve(cfg, init=init)
    result.save(out)
    if not args.quiet:
        print(result.short_summary())
        print(f"  written to {out}/")
    return EXIT_OK if result.solved else EXIT_FAILED


class _BadInput(Exception):
    pass


def main(argv=None) -> int:
    args = _parser().parse_args(argv)
    if args.version:
        from . import __version__

        print(f"kickocp {__version__}")
        return EXIT_OK
    if args.command is None:
        _parser().print_help()
        return EXIT_BAD_INPUT
    from .config import ConfigError

    try:
        return {"solve": _solve}[args.command](args)
    except (ConfigError, _BadInput, ValueError) as exc:
        print(f"kickocp: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("kickocp: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
