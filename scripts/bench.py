"""kickocp against rockit on identical problems, measured in the same run.

    python scripts/bench.py            # the full table (a few minutes), writes BENCHMARKS.md + bench.json
    python scripts/bench.py --quick    # tiny N, for the test suite: checks the script, not the speed
    python scripts/bench.py --fatrop   # also multiple shooting solved by fatrop (stage-wise layout)

Both tools get the same model equations (kickocp's CasADi functions), the same transcription
(Radau-3 collocation with one control per interval, rockit's DirectCollocation; or multiple
shooting with 4 RK4 steps per interval), the same N, Ipopt options and tolerances. rockit runs as
a plain script in its own process (scripts/peers/rockit_planar.py); "end to end" times whole
processes as a user runs them: `kickocp solve ...` against `python rockit_planar.py ...`.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
# The bench times solves. Verification runs in every one (and is timed), but --quick's tiny N miss
# the dynamics by more than the default verify.max_defect: lifted, so "solved" keeps meaning the
# solver converged and every other check passed.
BENCH_VERIFY = {"max_defect": 1.0}
PEER = ROOT / "scripts" / "peers" / "rockit_planar.py"
ROUNDHOUSE_PEER = ROOT / "scripts" / "peers" / "rockit_roundhouse.py"
CONFIG = ROOT / "configs" / "planar_front_kick.toml"
ENV = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))


def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import casadi

    return f"{cpu}, {os.cpu_count()} cores, Python {platform.python_version()}, CasADi {casadi.__version__}"


def have_rockit() -> bool:
    try:
        import rockit  # noqa: F401
    except ImportError:
        return False
    return True


def kickocp_case(method: str, N: int, refine: bool) -> dict:
    """``refine=False``: the same algorithm as rockit (one NLP from the guess); ``True``:
    kickocp's default, which starts large meshes from the solution on a coarse one."""
    import kickocp

    cfg = kickocp.load_config(CONFIG)
    cfg["verify"].update(BENCH_VERIFY)
    cfg["method"].update(name=method, N=N, controls="intervals")
    if not refine:
        cfg["method"]["refine_from"] = 0
    r = kickocp.solve(cfg)
    s = r.summary
    so = s.get("second_order", {})
    return {"cost": s["cost"], "iterations": s["iterations"], "build_time_s": s["build_time_s"],
            "solve_time_s": s["solve_time_s"], "solved": r.solved,
            "coarse_iterations": s.get("coarse_start", {}).get("iterations", 0),
            "certificate_s": so.get("time_s", float("nan")), "certificate_method": so.get("method", "none"),
            "certificate_proof": so.get("proof", ""), "verdict": so.get("verdict", "not computed")}


#: Rows up to this N (a solve of a few tenths of a second, whose time one scheduler hiccup can
#: double) are solved this many times, each time the best kept: solves are deterministic (the same
#: iterations and cost bit for bit), so only the times differ.
BEST_OF = (120, 3)


def one_nlp_case(method: str, N: int) -> dict:
    """:func:`kickocp_case` of one NLP from the guess (the first run's figures, which the rockit
    columns compare), with the best solve and certificate times of :data:`BEST_OF` runs for small N
    (the certificate section's)."""
    runs = [kickocp_case(method, N, refine=False) for _ in range(BEST_OF[1] if N <= BEST_OF[0] else 1)]
    return {**runs[0], "best_solve_time_s": min(r["solve_time_s"] for r in runs),
            "best_certificate_s": min(r["certificate_s"] for r in runs), "runs": len(runs)}


def rockit_case(method: str, N: int) -> dict:
    out = subprocess.run([sys.executable, str(PEER), method, str(N)], capture_output=True, text=True, env=ENV,
                         cwd=ROOT, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def roundhouse_case(N: int) -> dict:
    """Multiple shooting (kickocp: RKMK4 on the group; rockit: RK4 in the ambient space).

    kickocp starts from the maximal-torus guess, which lands in the same basin as rockit's
    plain geodesic lift with zero momenta (kickocp's own lift guess, with momenta, reaches the
    dearer optimum 4.1246 with ms unless the config's coarse start is used: docs/roundhouse.md).
    A solve from a given guess has no coarse start, so both tools solve one NLP at N.
    """
    import kickocp
    from kickocp.starts import torus_guess

    cfg = kickocp.load_config(ROOT / "configs" / "roundhouse_kick.toml")
    cfg["verify"].update(BENCH_VERIFY)
    cfg["method"].update(name="ms", N=N)
    spec = kickocp.build_spec(cfg)  # the torus guess moves the run spec to the planar kick (the edge's checks)
    t = time.perf_counter()
    guess, _ = torus_guess(spec)
    planar_time = time.perf_counter() - t
    r = kickocp.solve(cfg, guess=guess)
    s = r.summary
    k = {"cost": s["cost"], "iterations": s["iterations"], "build_time_s": s["build_time_s"] + planar_time,
         "solve_time_s": s["solve_time_s"], "solved": r.solved, "unit_norm_error": s["max_unit_norm_error"]}
    cfg["solver"]["threads"] = 2  # the interval derivatives on both cores (same iterates)
    threaded = kickocp.solve(cfg, guess=guess)
    k["threads2_solve_time_s"] = threaded.summary["solve_time_s"]
    k["threads2_same_cost"] = threaded.cost == r.cost
    peer = {}
    if have_rockit():
        out = subprocess.run([sys.executable, str(ROUNDHOUSE_PEER), str(N)], capture_output=True, text=True,
                             env=ENV, cwd=ROOT, check=True)
        peer = json.loads(out.stdout.strip().splitlines()[-1])
    return {"method": "roundhouse ms", "N": N, "kickocp": k, "rockit": peer}


def wall(cmd: list[str], repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True, env=ENV, cwd=ROOT)
        best = min(best, time.perf_counter() - t)
    return best


def compile_bytecode() -> None:
    """Byte-compile kickocp, as ``pip install`` does: this machine sets PYTHONDONTWRITEBYTECODE,
    which would otherwise make every process compile kickocp's sources again (about 25 ms;
    rockit and the other installed packages are compiled already)."""
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(ROOT / "kickocp")], check=True, env=ENV)


def end_to_end(N: int, repeat: int, out_dir: Path) -> dict:
    compile_bytecode()
    # The --quick N misses the dynamics by more than verify.max_defect (exit 1): lifted, so that the
    # run exits 0; every check, the certificate included, still runs and is timed.
    kick = [sys.executable, "-m", "kickocp", "solve", "--config", str(CONFIG), "--N", str(N), "--set",
            "method.controls=intervals", "--set", "verify.max_defect=1.0", "--out", str(out_dir), "-q"]
    peer = [sys.executable, str(PEER), "collocation", str(N)]
    k, r = wall(kick, repeat), (wall(peer, repeat) if have_rockit() else np.nan)
    floor = wall([sys.executable, "-c", "import casadi"], repeat)
    return {"kickocp_s": k, "rockit_s": r, "ratio": r / k, "import_casadi_s": floor, "repeat": repeat}


BUSY = ("import numpy as np, time\n"  # a busy process: matrix products on numpy's BLAS
        "a = np.random.default_rng(0).random((700, 700))\n"
        "end = time.time() + {seconds}\n"
        "while time.time() < end:\n"
        "    a = a @ a; a /= np.abs(a).max()\n")
#: The busy processes of the loaded rows: one core's worth (one BLAS thread: another user's job
#: on one of the cores) and numpy's default, a BLAS thread on every core (the whole machine).
BUSY_THREADS = {"one core": "1", "every core": None}


BLAS_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "KICKOCP_BLAS_THREADS")


def _timed(cmd: list[str], env: dict) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, check=True, capture_output=True, env=env, cwd=ROOT)
    return time.perf_counter() - t


#: The machine's own ratio beside the same busy process: a pure-Python loop (one thread, no BLAS,
#: no I/O, about as long as the solve) timed alone and beside it, in the same run. A single-threaded
#: program beside one busy process on 2 cores should run at 1x; where this loop slows down too, the
#: cores are not the machine's alone (other jobs, the hypervisor's sharing of the physical cores)
#: and kickocp's ratio is read against it.
REFERENCE = "s = 0\nfor i in range(3_000_000): s += i * i\n"


def loaded_case(N: int, repeat: int, out_dir: Path) -> dict:
    """A whole ``kickocp solve`` beside one busy process (matrix products, :data:`BUSY_THREADS`),
    against the same command on its own: medians of ``repeat`` runs each, the idle runs before and
    after the loaded ones (the machine's drift), each run beside the :data:`REFERENCE` loop's."""
    compile_bytecode()
    kick = [sys.executable, "-m", "kickocp", "solve", "--config", str(CONFIG), "--N", str(N), "--set",
            "verify.max_defect=1.0", "--out", str(out_dir), "-q"]
    reference = [sys.executable, "-S", "-c", REFERENCE]
    # kickocp runs on its own thread setting (kickocp.threads), inheriting none from this shell.
    plain = {k: v for k, v in ENV.items() if k not in BLAS_VARIABLES}

    def runs() -> tuple[list[float], list[float]]:
        pairs = [(_timed(kick, plain), _timed(reference, plain)) for _ in range(repeat)]
        return [k for k, _ in pairs], [r for _, r in pairs]

    idle, idle_reference = runs()
    out = {"repeat": repeat, "busy": {}}
    for name, threads in BUSY_THREADS.items():
        env = plain if threads is None else {**plain, "OPENBLAS_NUM_THREADS": threads}
        busy = subprocess.Popen([sys.executable, "-c", BUSY.format(seconds=60 + 20 * repeat * max(idle))], env=env)
        try:
            time.sleep(0.5)  # the busy process is multiplying
            loaded, loaded_reference = runs()
        finally:
            busy.kill()
            busy.wait()
        out["busy"][name] = {"loaded_s": float(np.median(loaded)), "loaded_worst_s": max(loaded),
                             "reference_s": float(np.median(loaded_reference))}
    after, after_reference = runs()
    out["idle_s"], out["reference_idle_s"] = float(np.median(idle + after)), float(np.median(idle_reference + after_reference))
    for b in out["busy"].values():
        b["ratio"] = b["loaded_s"] / out["idle_s"]
        b["machine_ratio"] = b["reference_s"] / out["reference_idle_s"]
    out["ratio"] = out["busy"]["one core"]["ratio"]
    return out


def resolve_case(N: int, repeat: int, out_dir: Path) -> dict:
    """Warm re-solves, each after changing the effort weight a by 10 % (a = 1.1^k a0,
    k = 1..repeat, one after the other as a user's loop runs them), against cold solves of the
    same changed problems: in the same process (``kickocp.solve``: build and solve from the
    default guess) and as a user without a live solver runs one (a whole ``kickocp solve``
    process with ``--set cost.a=...``). Medians over the ``repeat`` changes."""
    import kickocp

    cfg = kickocp.load_config(CONFIG)
    cfg["verify"].update(BENCH_VERIFY)
    cfg["method"].update(N=N)
    a = [cfg["cost"]["a"] * 1.1**k for k in range(1, repeat + 1)]
    solver = kickocp.DirectSolver(cfg)
    first = solver.solve()
    warms, again = [], []
    for value in a:
        t = time.perf_counter()
        again.append(solver.solve(cost={"a": value}))
        warms.append(time.perf_counter() - t)
    colds, fresh = [], []
    for value in a:
        changed = dict(cfg, cost=dict(cfg["cost"], a=value))
        t = time.perf_counter()
        fresh.append(kickocp.solve(changed))
        colds.append(time.perf_counter() - t)
    compile_bytecode()
    processes = []
    for value in a:
        cmd = [sys.executable, "-m", "kickocp", "solve", "--config", str(CONFIG), "--N", str(N), "--set",
               f"cost.a={value!r}", "--set", "verify.max_defect=1.0", "--out", str(out_dir), "-q"]
        processes.append(wall(cmd, 1))
    cold, warm, process = (float(np.median(x)) for x in (colds, warms, processes))
    agree = all(w.solved and abs(w.cost - c.cost) < 1e-8 * abs(c.cost) for w, c in zip(again, fresh))
    return {"cold_s": cold, "warm_s": warm, "process_s": process, "ratio": cold / warm, "process_ratio": process / warm,
            "cold_iterations": fresh[0].summary["iterations"], "cold_build_s": float(np.median([c.summary["build_time_s"] for c in fresh])),
            "warm_iterations": [w.summary["iterations"] for w in again],
            "warm_ipopt_s": float(np.median([w.summary["solve_time_s"] for w in again])),
            "warm_certificate_s": float(np.median([w.summary.get("second_order", {}).get("time_s", float("nan")) for w in again])),
            "warm_cost": again[0].cost,
            "fresh_cost": fresh[0].cost, "first_cost": first.cost, "agree": agree}


def fatrop_rows(Ns) -> list[dict]:
    """Planar multiple shooting (RK4 x4) in the stage-wise layout, solved by Ipopt and by fatrop.

    Both solvers get the same NLP (StagewiseMultipleShooting: t1 a state at every node), the same
    tolerance 1e-10 and the same default guess (no coarse start); one run each (timings of a shared machine are
    noisy: compare within a row, not across runs).
    """
    import kickocp

    rows = []
    for N in Ns:
        row = {"N": N}
        for solver in ("ipopt", "fatrop"):
            cfg = kickocp.load_config(CONFIG)
            cfg["verify"].update(BENCH_VERIFY)
            cfg["method"].update(name="ms", N=N, layout="stagewise", refine_from=0)  # one NLP from the guess
            cfg["solver"]["name"] = solver
            r = kickocp.solve(cfg)
            s = r.summary
            row[solver] = {"cost": s["cost"], "final_time": s["final_time"], "iterations": s["iterations"],
                           "build_time_s": s["build_time_s"], "solve_time_s": s["solve_time_s"], "solved": r.solved}
        rows.append(row)
    return rows


def fatrop_markdown(rows: list[dict]) -> list[str]:
    lines = ["", "## Multiple shooting with fatrop", "",
             "Planar front kick, multiple shooting (RK4 x4) in the stage-wise layout fatrop needs (t1 carried as a "
             "state; `solver.name = \"fatrop\"`), the same NLP solved by Ipopt and by fatrop (tol 1e-10, exact "
             "Hessian, one NLP from the default guess). One run each. Ratio: Ipopt / fatrop solve time (above 1: fatrop is faster).", "",
             "| N | Ipopt build | Ipopt solve | Ipopt iter | fatrop build | fatrop solve | fatrop iter | solve ratio | Ipopt cost | fatrop cost | costs |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for row in rows:
        i, f = row["ipopt"], row["fatrop"]
        agree = i["solved"] and f["solved"] and abs(i["cost"] - f["cost"]) <= 1e-8 * abs(i["cost"])
        note = "agree" if agree else ("a solve failed" if not (i["solved"] and f["solved"])
                                      else f"differ by {abs(i['cost'] - f['cost']):.1e}")
        lines.append(f"| {row['N']} | {i['build_time_s']:.3f} | {i['solve_time_s']:.3f} | {i['iterations']} "
                     f"| {f['build_time_s']:.3f} | {f['solve_time_s']:.3f} | {f['iterations']} "
                     f"| {i['solve_time_s'] / f['solve_time_s']:.2f}x | {i['cost']:.10f} | {f['cost']:.10f} | {note} |")
    return lines


def coarse_start() -> tuple[int, int]:
    """kickocp's default coarse mesh, and the smallest N whose solve starts from it."""
    from kickocp.config import resolve
    from kickocp.direct import REFINE_RATIO

    coarse = resolve({})["method"]["refine_from"]
    return coarse, REFINE_RATIO * coarse


def fit_exponent(Ns, times) -> float:
    return float(np.polyfit(np.log(Ns), np.log(times), 1)[0])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="tiny N and one repeat (checks the script only)")
    parser.add_argument("--out", default=str(ROOT / "BENCHMARKS.md"))
    parser.add_argument("--json", default=str(ROOT / "bench.json"))
    parser.add_argument("--repeat", type=int, default=3, help="end-to-end runs per tool (best is kept)")
    parser.add_argument("--note", default="", help="a sentence on the conditions of the run, printed under the title")
    parser.add_argument("--fatrop", action="store_true", help="add the multiple-shooting rows solved by fatrop")
    parser.add_argument("--certificate", action="store_true",
                        help="only the certificate section (one NLP per row, the busy-process row), printed; no file written")
    parser.add_argument("--busy", action="store_true",
                        help="only the busy-process row, with the machine's own ratio beside it, printed; no file written")
    parser.add_argument("--athlete", action="store_true",
                        help="only the athlete kicks against a plain CasADi Opti script (scripts/bench_athlete.py)")
    args = parser.parse_args(argv)
    if args.athlete:
        sys.path.insert(0, str(ROOT / "scripts"))
        from bench_athlete import main as athlete_main

        athlete_main(["--repeat", str(min(args.repeat, 3))])
        return 0
    Ns = [6, 12] if args.quick else [30, 60, 120, 240, 480]
    repeat = 1 if args.quick else args.repeat
    if args.busy:
        ld = loaded_case(60 if not args.quick else Ns[1], repeat, Path(args.json).with_suffix(".e2e"))
        print(f"kickocp solve alone {ld['idle_s']:.3f} s; the reference loop alone {ld['reference_idle_s']:.3f} s")
        for name, b in ld["busy"].items():
            print(f"  beside a busy process ({name}): kickocp {b['loaded_s']:.3f} s, {b['ratio']:.2f}x; "
                  f"the reference loop {b['reference_s']:.3f} s, {b['machine_ratio']:.2f}x")
        return 0
    if args.certificate:
        print("\n".join(certificate_markdown(certificate_report(Ns, repeat, Path(args.json).with_suffix(".e2e")))))
        return 0
    rockit = have_rockit()
    if not rockit:
        print("rockit is not installed (pip install 'kickocp[bench]'): kickocp columns only", file=sys.stderr)

    rows = []
    for method in ("collocation", "ms"):
        for N in Ns:
            print(f"  {method} N={N} ...", file=sys.stderr, flush=True)
            k = one_nlp_case(method, N)
            # kickocp's default differs only where it starts from a coarse mesh
            default = kickocp_case(method, N, refine=True) if N >= coarse_start()[1] else k
            r = rockit_case(method, N) if rockit else {}
            rows.append({"method": method, "N": N, "kickocp": k, "kickocp_default": default, "rockit": r})
    print(f"  roundhouse ms N={Ns[1]} ...", file=sys.stderr, flush=True)
    roundhouse = roundhouse_case(Ns[1])
    e2e = end_to_end(Ns[1], repeat, Path(args.json).with_suffix(".e2e"))
    print(f"  loaded N={Ns[1]} ...", file=sys.stderr, flush=True)
    loaded = loaded_case(Ns[1], min(repeat, 3), Path(args.json).with_suffix(".e2e"))  # the same scratch result folder
    print(f"  re-solves N={Ns[1]} ...", file=sys.stderr, flush=True)
    resolve = resolve_case(Ns[1], 5 if not args.quick else 2, Path(args.json).with_suffix(".resolve"))
    exponents = {m: fit_exponent(Ns, [row["kickocp"]["solve_time_s"] for row in rows if row["method"] == m])
                 for m in ("collocation", "ms")}
    default_exponents = {m: fit_exponent(Ns, [row["kickocp_default"]["solve_time_s"] for row in rows if row["method"] == m])
                         for m in ("collocation", "ms")}
    per_iteration = {m: fit_exponent(Ns, [row["kickocp"]["solve_time_s"] / row["kickocp"]["iterations"]
                                          for row in rows if row["method"] == m]) for m in ("collocation", "ms")}
    certificate_exponents = {m: fit_exponent(Ns, [row["kickocp"]["best_certificate_s"] for row in rows if row["method"] == m])
                             for m in ("collocation", "ms")}
    report = {"machine": machine(), "rows": rows, "roundhouse": roundhouse, "end_to_end": e2e, "resolve": resolve,
              "loaded": loaded, "certificate_exponent": certificate_exponents, "solve_time_exponent": exponents, "per_iteration_exponent": per_iteration,
              "default_solve_time_exponent": default_exponents, "coarse_start": coarse_start(),
              "quick": args.quick, "note": args.note}
    if args.fatrop:
        print("  ms with fatrop ...", file=sys.stderr, flush=True)
        report["fatrop"] = fatrop_rows(Ns)
    Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    Path(args.out).write_text(markdown(report))
    print(markdown(report))
    return 0


def markdown(rep: dict) -> str:
    lines = ["# Benchmarks: kickocp against rockit", "",
             f"Generated by `python scripts/bench.py`{' --quick (tiny N: not a measurement)' if rep['quick'] else ''}"
             f" on {rep['machine']}. Times in seconds; ratios are rockit / kickocp (above 1: kickocp is faster)."
             + (f" {rep['note']}" if rep.get("note") else ""),
             "", "Planar front kick, Radau-3 collocation with one control per interval (rockit's DirectCollocation)"
             " and multiple shooting (RK4 x4), same model equations, N, Ipopt options (tol 1e-10, exact Hessian).",
             "rockit builds its NLP inside `solve()`, so its build and solve are one column.", "",
             "The kickocp columns run the same algorithm as rockit (one NLP from the guess, `method.refine_from = 0`); "
             f"the last column is kickocp's default, which for N >= {rep['coarse_start'][1]} first solves at N = "
             f"{rep['coarse_start'][0]} and starts from that "
             "solution (its times include the coarse build and solve).", "",
             "| method | N | kickocp build | kickocp solve | kickocp iter | rockit build+solve | rockit iter | ratio (build+solve) | kickocp cost | rockit cost | costs | kickocp default build+solve (iter) |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for row in rep["rows"]:
        k, r, d = row["kickocp"], row["rockit"], row["kickocp_default"]
        total = k["build_time_s"] + k["solve_time_s"]
        dflt = (f"{d['build_time_s'] + d['solve_time_s']:.3f} ({d['iterations']} + {d['coarse_iterations']} at N = {rep['coarse_start'][0]})"
                if d.get("coarse_iterations") else "same")
        if r:
            agree = abs(k["cost"] - r["cost"]) <= 1e-7 * abs(k["cost"])
            note = "agree" if agree else f"differ by {abs(k['cost'] - r['cost']):.1e} (different local optimum or iterate)"
            lines.append(f"| {row['method']} | {row['N']} | {k['build_time_s']:.3f} | {k['solve_time_s']:.3f} | {k['iterations']} "
                         f"| {r['build_and_solve_time_s']:.3f} | {r['iterations']} | {r['build_and_solve_time_s'] / total:.1f}x "
                         f"| {k['cost']:.10f} | {r['cost']:.10f} | {note} | {dflt} |")
        else:
            lines.append(f"| {row['method']} | {row['N']} | {k['build_time_s']:.3f} | {k['solve_time_s']:.3f} | {k['iterations']} "
                         f"| – | – | – | {k['cost']:.10f} | – | rockit not installed | {dflt} |")
    rh = rep["roundhouse"]
    k, r = rh["kickocp"], rh["rockit"]
    total = k["build_time_s"] + k["solve_time_s"]
    lines += ["", "## Roundhouse kick (multiple shooting, N = %d)" % rh["N"], "",
              "kickocp: RKMK4 x4 on the group from the maximal-torus guess (its build column includes the planar "
              "solve behind that guess); rockit: RK4 x4 on the ambient quaternion from a geodesic-lift guess.", ""]
    if r:
        agree = abs(k["cost"] - r["cost"]) <= 1e-6 * abs(k["cost"])
        lines += ["| tool | build | solve | iterations | cost | max abs(abs(q) - 1) |", "| --- | --- | --- | --- | --- | --- |",
                  f"| kickocp | {k['build_time_s']:.2f} | {k['solve_time_s']:.2f} | {k['iterations']} | {k['cost']:.10f} | {k['unit_norm_error']:.1e} |",
                  f"| rockit | {r['build_and_solve_time_s']:.2f} (build+solve) | | {r['iterations']} | {r['cost']:.10f} | {r['unit_norm_error']:.1e} |",
                  "", f"Ratio (build+solve): **{r['build_and_solve_time_s'] / total:.1f}x**. With `solver.threads = 2` (the "
                  f"interval derivatives on both cores; rockit has no counterpart) kickocp's solve takes "
                  f"{k['threads2_solve_time_s']:.2f} s, {'the same cost to the last bit' if k['threads2_same_cost'] else 'A DIFFERENT COST'}. Costs "
                  + ("agree to 1e-6 (the integrators differ: RKMK4 on the group, RK4 off it)." if agree else
                     f"differ by {abs(k['cost'] - r['cost']):.1e}: different local optima of this multi-modal problem.")]
    else:
        lines += [f"kickocp: build {k['build_time_s']:.2f} s, solve {k['solve_time_s']:.2f} s, cost {k['cost']:.10f} (rockit not installed)"]
    e = rep["end_to_end"]
    ex = rep["solve_time_exponent"]
    dx = rep["default_solve_time_exponent"]
    rs = rep["resolve"]
    lines += ["", "## End to end (whole process, best of runs)", "",
              f"`kickocp solve` {e['kickocp_s']:.2f} s against the rockit script {e['rockit_s']:.2f} s: "
              f"**{e['ratio']:.1f}x** (collocation, N = {rep['rows'][1]['N']}, one control per interval, {e.get('repeat', 3)} "
              f"runs each). Python start-up and `import casadi` alone take {e['import_casadi_s']:.2f} s of that. kickocp's "
              "bytecode is compiled first, as `pip install` does (this machine sets PYTHONDONTWRITEBYTECODE, which would "
              "otherwise make every process compile kickocp's sources, about 25 ms).",
              "", "## Scaling in N", "",
              f"Fitted exponent of kickocp's solve time in N (N = {rep['rows'][0]['N']}..{rep['rows'][len(rep['rows']) // 2 - 1]['N']}), "
              f"kickocp's default (coarse start for N >= {rep['coarse_start'][1]}): collocation **{dx['collocation']:.2f}**, multiple shooting "
              f"**{dx['ms']:.2f}**. One NLP from the guess (rockit's algorithm): collocation {ex['collocation']:.2f}, "
              f"multiple shooting {ex['ms']:.2f}; per Ipopt iteration {rep['per_iteration_exponent']['collocation']:.2f} and "
              f"{rep['per_iteration_exponent']['ms']:.2f}: the rest is Ipopt needing more iterations on finer meshes "
              "from the same guess, which the coarse start removes.",
              "", "## Warm re-solve", "",
              f"Changing the effort weight a by 10 % (a = 1.1^k a0, k = 1..{len(rs['warm_iterations'])}, one change after "
              f"the other; collocation, N = {rep['rows'][1]['N']}). Warm: one `DirectSolver` re-solves each changed "
              f"problem (nothing rebuilt, primal and dual start from the last solution): {rs['warm_s']:.4f} s (median; "
              f"{rs['warm_ipopt_s']:.4f} s of it in the solver stage: the Newton re-solve, Ipopt where that refuses"
              + (f", {rs['warm_certificate_s']:.4f} s in the second-order certificate; the rest the other checks of the "
                 "returned trajectory (CVODES defects, the path between nodes) and the Result" if "warm_certificate_s" in rs else "")
              + f"), {', '.join(map(str, rs['warm_iterations']))} Newton steps (Ipopt iterations where Ipopt solved). "
              "Cold, the same changed problems:", "",
              "| cold solve | median | warm re-solve faster by |", "| --- | --- | --- |",
              f"| a whole `kickocp solve --set cost.a=...` process (the end-to-end row's measure, this config's "
              f"controls) | {rs['process_s']:.3f} s | "
              f"**{rs['process_ratio']:.1f}x** |",
              f"| `kickocp.solve` in the same process (build {rs['cold_build_s']:.3f} s, then {rs['cold_iterations']} "
              f"iterations from the default guess) | {rs['cold_s']:.3f} s | **{rs['ratio']:.1f}x** |", "",
              f"Costs {'agree with' if rs['agree'] else 'DIFFER from'} the cold solves' to 1e-8 "
              f"(first: {rs['warm_cost']:.10f} against {rs['fresh_cost']:.10f}).", ""]
    if rep.get("certificate_exponent"):
        lines += certificate_markdown(rep) + [""]
    if rep.get("fatrop"):
        lines += fatrop_markdown(rep["fatrop"]) + [""]
    return "\n".join(lines)


def certificate_report(Ns, repeat: int, out_dir: Path) -> dict:
    """The certificate section's figures alone: kickocp's one-NLP rows and the busy-process row."""
    rows = []
    for method in ("collocation", "ms"):
        for N in Ns:
            print(f"  {method} N={N} ...", file=sys.stderr, flush=True)
            rows.append({"method": method, "N": N, "kickocp": one_nlp_case(method, N)})
    print(f"  loaded N={Ns[1]} ...", file=sys.stderr, flush=True)
    exponents = {m: fit_exponent(Ns, [row["kickocp"]["best_certificate_s"] for row in rows if row["method"] == m])
                 for m in ("collocation", "ms")}
    return {"rows": rows, "certificate_exponent": exponents, "loaded": loaded_case(Ns[1], min(repeat, 3), out_dir)}


def certificate_markdown(rep: dict) -> list[str]:
    """The second-order certificate's time beside Ipopt's (the one-NLP rows above), its method,
    its fitted exponent in N, and a whole ``kickocp solve`` beside a busy process."""
    cx, ld = rep["certificate_exponent"], rep["loaded"]
    lines = ["## Second-order certificate", "",
             "Every result carries a second-order certificate (docs/direct.md): one sparse Cholesky factorisation of "
             "the augmented Hessian on the active set (`structured`, proof `augmented Hessian`), else the inertia of "
             "the KKT matrix by block elimination in stage order (`structured`, `KKT inertia`), the dense reduced "
             "Hessian where neither decides (`dense`). Its time beside Ipopt's solve time, the rows above (one NLP "
             f"from the guess; times in s, each the best of {BEST_OF[1]} identical solves up to N = {BEST_OF[0]}):", "",
             "| method | N | Ipopt solve (s) | certificate (s) | certificate / Ipopt | how | verdict |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for row in rep["rows"]:
        k = row["kickocp"]
        how = k["certificate_method"] + (f" ({k['certificate_proof']})" if k.get("certificate_proof") and
                                         k["certificate_method"] == "structured" else "")
        lines.append(f"| {row['method']} | {row['N']} | {k['best_solve_time_s']:.3f} | {k['best_certificate_s']:.3f} "
                     f"| {100 * k['best_certificate_s'] / k['best_solve_time_s']:.0f} % | {how} | {k['verdict']} |")
    lines += ["", f"Fitted exponent of the certificate time in N: collocation **{cx['collocation']:.2f}**, multiple "
              f"shooting **{cx['ms']:.2f}**.", "",
              f"Beside one busy process (numpy matrix products), a whole `kickocp solve` (collocation, "
              f"N = {rep['rows'][1]['N']}; medians of {ld['repeat']} runs) takes, against {ld['idle_s']:.2f} s alone:"]
    for name, b in ld["busy"].items():
        what = ("one BLAS thread: one of the two cores busy" if name == "one core" else
                "numpy's default, a BLAS thread on every core: the whole machine busy, so a fair share of the "
                "cores is 2/3 of one for kickocp's thread, 1.5x at best")
        lines.append(f"- {name} ({what}): {b['loaded_s']:.2f} s (worst {b['loaded_worst_s']:.2f} s), **{b['ratio']:.2f}x**"
                     + (f"; the machine's own ratio, a pure-Python loop alone and beside the same busy process: "
                        f"{b['machine_ratio']:.2f}x" if "machine_ratio" in b else ""))
    lines += ["", "kickocp's own BLAS runs on one thread (`KICKOCP_BLAS_THREADS`, kickocp.threads), CasADi's OpenBLAS "
              "under Ipopt's MUMPS too."]
    return lines


if __name__ == "__main__":
    sys.exit(main())
