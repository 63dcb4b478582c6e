"""Regenerate the measured tables of docs/replan.md from the runs' own files.

    kickocp replan --config configs/replan_front_jump.toml --out results/replan_front_jump
    kickocp replan --config configs/replan_roundhouse_jump.toml --out results/replan_roundhouse_jump
    kickocp replan --config configs/replan_front_random.toml --runs 200 --workers 2 --out results/replan_front_random
    kickocp replan --config configs/replan_front_random_position.toml --runs 200 --workers 2 --out results/replan_front_random_position
    (results/replan_front_random_before: the third command's output with the controller before the aim within reach;
     results/replan_front_random_iter50: the same with replan.hpipm = { iter_max = 50 })
    OPENBLAS_NUM_THREADS=1 python scripts/bench_replan.py --kicks front      # results/bench_replan.json
    python scripts/replan_tables.py [--write]

Reads DIR/replan.json, DIR/replan_study.json and the benchmark's JSON, prints the Markdown; with
``--write`` keeps the figures in docs/replan_figures.json and replaces the block between the
markers in docs/replan.md. tests/test_replan.py checks that the doc's block is this script's
rendering of docs/replan_figures.json (no number typed by hand).
"""

from __future__ import annotations

import argparse
import csv
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC, FIGURES = ROOT / "docs" / "replan.md", ROOT / "docs" / "replan_figures.json"
BEGIN, END = "<!-- replan-tables: scripts/replan_tables.py -->", "<!-- /replan-tables -->"


def _mm(m) -> str:
    return f"{1e3 * m:.1f} mm"


def _limits(f) -> str:
    return "honoured" if f["limits_honoured"] else f"largest excess {f['max_limit_excess']:.1e} T0"


def _per(f, key) -> str:
    p = f[key]
    return f"{p['p50']:.1f} / {p['p99']:.1f} / {p['max']:.1f} ms"


def kick_table(name: str, f: dict) -> list[str]:
    c = f["controller"]
    load = ", ".join(f"{v:.1f}" for v in f["load_average"])
    lines = [f"**{name}** (`{f['config']}`: period {1e3 * c['period']:g} ms, N = {c['N']}, HPIPM `{c['hpipm_mode']}`, eigenvalue floor {c['regularisation']:g}; "
             f"load average at the end {load} on 2 cores):", "",
             "| | miss at impact | toe speed | strength limits | per period CPU p50 / p99 / max | wall p50 / p99 / max |",
             "|---|---|---|---|---|---|",
             f"| real-time iteration ({f['replans']} re-plans) | {_mm(f['miss_m'])} | {f['toe_speed']:.3f} m/s | {_limits(f)} "
             f"| {_per(f, 'cpu_ms')} | {_per(f, 'latency_ms')} |"]
    if "full_resolve" in f:
        r = f["full_resolve"]
        lines.append(f"| full Ipopt re-solve every period | {_mm(r['miss_m'])} | {r['toe_speed']:.3f} m/s | {_limits(r)} "
                     f"| {_per(r, 'cpu_ms')} | {_per(r, 'latency_ms')} |")
    o, opt = f["open_loop"], f["offline_optimum"]
    lines += [f"| open loop (first plan, blind) | {_mm(o['miss_m'])} | {o['toe_speed']:.3f} m/s | {_limits(o)} | — | — |",
              f"| offline optimum for the final target (N = {opt['N']}) | — | {opt['toe_speed']:.3f} m/s | — | — | — |", "",
              f"Closed-loop toe speed {100 * opt['toe_speed_ratio']:.1f} % of the offline optimum; HPIPM did not report "
              f"success in {f['solver_failures']} of {f['replans']} QPs"
              + (f" ({', '.join(f'status {k}: {v}' for k, v in sorted(f['solver_failure_statuses'].items()))})"
                 if f.get("solver_failure_statuses") else "")
              + f"; {f['softened_periods']} re-solved softened; the envelope projection moved the torque in "
              f"{f['projected']['periods']} period(s), by at most {f['projected']['largest_move']:.1e} T0."]
    return lines


STUDIES = (("front_random", "Front kick, random target moving like a body: OU velocity"),
           ("front_random_position", "Front kick, random target with a rough path: OU position"))


def study_table(s: dict, name: str = "Front kick, random target") -> list[str]:
    m, o = s["miss_m"], s["open_loop"]["miss_m"]
    v, ov = s["toe_speed"], s["open_loop"]["toe_speed"]
    load = ", ".join(f"{x:.1f}" for x in s["load_average"])
    return [f"**{name}** (`{s['config']}`, {s['runs']} runs: {s['target_motion']}; "
            f"load average at the end {load}):", "",
            f"| {s['runs']} runs | hit rate (miss < {1e3 * s['hit_radius_m']:.0f} mm) | miss p5 / p50 / p95 / max | toe speed p5 / p50 / p95 |",
            "|---|---|---|---|",
            f"| closed loop (real-time iteration) | {100 * s['hit_rate']:.1f} % | {1e3 * m['p5']:.1f} / {1e3 * m['p50']:.1f} / "
            f"{1e3 * m['p95']:.1f} / {1e3 * m['max']:.1f} mm | {v['p5']:.2f} / {v['p50']:.2f} / {v['p95']:.2f} m/s |",
            f"| open loop (first plan, blind) | {100 * s['open_loop']['hit_rate']:.1f} % | {1e3 * o['p5']:.1f} / {1e3 * o['p50']:.1f} / "
            f"{1e3 * o['p95']:.1f} / {1e3 * o['max']:.1f} mm | {ov['p50']:.2f} m/s (one plan) |", "",
            f"Where the misses come from: the target's move during the last hold (after the last measurement) is "
            f"{1e3 * s['target_last_hold_m']['p50']:.1f} mm at the median, {1e3 * s['target_last_hold_m']['p95']:.1f} mm at p95: "
            f"a toe exactly at the target last seen would have hit in {100 * s['hit_rate_if_at_last_seen']:.1f} % of the runs. "
            f"The toe's distance to the target last seen is {1e3 * s['miss_last_seen_m']['p50']:.1f} mm at the median, "
            f"{1e3 * s['miss_last_seen_m']['p95']:.1f} mm at p95 (the part the leg did not follow). "
            f"{100 * s['runs_softened']:.0f} % of the runs re-solved at least one QP softened; every applied torque was within "
            f"the strength limits in {100 * s['limits_honoured_rate']:.1f} % of the runs; the per-run CPU p99 was "
            f"{s['cpu_p99_ms']['p50']:.1f} ms at the median run."] + by_distance_lines(s)


VARIANTS = (("front_random_before", "with the controller before the aim was kept within the leg's reach and before the time reserve"),
            ("front_random_iter50", "with HPIPM at 50 iterations instead of 30 (the same code otherwise)"))


def before_lines(b: dict, what: str) -> list[str]:
    """The same study run by another controller (``what``)."""
    m = b["miss_m"]
    shell = None if "reach_criterion" in b else b.get("hit_rate_within_reach")  # the shell's, before the workspace
    return [f"The same {b['runs']} seeds {what} (`{b['config']}` as it was: {b['target_motion']}): closed-loop hit rate "
            f"{100 * b['hit_rate']:.1f} %, miss p50 / p95 {1e3 * m['p50']:.1f} / {1e3 * m['p95']:.1f} mm"
            + (f"; it hit {100 * b['hit_rate_within_reach']:.1f} % of the {b['runs_within_reach']} runs within reach"
               if "reach_criterion" in b else "")
            + (f"; it hit {100 * shell:.1f} % of the runs whose target ended within the reach shell" if shell is not None else "")
            + f"; the median run's CPU p99 {b['cpu_p99_ms']['p50']:.1f} ms."]


def by_distance(runs_csv: Path, radius: float) -> list[dict]:
    """The closed loop's hit rate grouped by how far the target ended from the first plan's aim
    (the open loop's miss, runs.csv), the edges in m."""
    rows = list(csv.DictReader(runs_csv.open()))
    miss = [float(r["miss_m"]) for r in rows]
    moved = [float(r["open_loop_miss_m"]) for r in rows]
    out = []
    for lo, hi in ((0.0, 0.1), (0.1, 0.15), (0.15, 0.2), (0.2, None)):
        inside = [m for m, d in zip(miss, moved) if d >= lo and (hi is None or d < hi)]
        out.append({"from_m": lo, "to_m": hi, "runs": len(inside),
                    "hit_rate": sum(m < radius for m in inside) / len(inside) if inside else None})
    return out


def by_distance_lines(s: dict) -> list[str]:
    lines = []
    if s.get("reach_criterion"):
        within = s["hit_rate_within_reach"]
        lines = ["", f"The target ended out of the leg's reach (farther than the hit radius from every point the toe can occupy "
                 f"with the knee and hip in their ranges, whatever the time or strength: kickocp/replan/reach.py) in "
                 f"{100 * s['out_of_reach_rate']:.1f} % of the runs"
                 + (f" ({s['out_of_reach_at_impact_only']} of them within reach at some millisecond of the budget's last 0.15 s)"
                    if s.get("out_of_reach_at_impact_only") else "")
                 + f"; the reach shell alone ({1e3 * s['reach_m'][0]:.0f} to {1e3 * s['reach_m'][1]:.0f} mm from the hip) "
                 f"excluded {100 * s['out_of_shell_rate']:.1f} %. "
                 + (f"The closed loop hit {100 * within:.1f} % of the {s['runs_within_reach']} runs within reach."
                    if within is not None else "No run ended within reach.")]
        never = round(s["out_of_reach_rate"] * s["runs"]) - s.get("out_of_reach_at_impact_only", 0)
        lines[-1] += (f" Out of reach at every millisecond of the budget's last 0.15 s (the min-time kicks from rest measured arrive no sooner, docs/replan.md): "
                      f"{never} runs, so no controller hits more than {100 * (1 - never / s['runs']):.1f} % of these {s['runs']} runs.")
    elif s.get("reach_m"):
        within = s["hit_rate_within_reach"]
        lines = ["", f"The target ended outside the leg's reach ({1e3 * s['reach_m'][0]:.0f} to {1e3 * s['reach_m'][1]:.0f} mm "
                 f"from the hip, whatever the time or strength) in {100 * s['out_of_reach_rate']:.1f} % of the runs; "
                 + (f"the closed loop hit {100 * within:.1f} % of the others." if within is not None else "in every run.")]
    if "by_open_loop_miss" not in s:
        return lines
    parts = [f"{100 * g['from_m']:.0f}" + (f"–{100 * g['to_m']:.0f}" if g["to_m"] else "+") + " cm: "
             + (f"{100 * g['hit_rate']:.0f} % of {g['runs']}" if g["runs"] else "no runs") for g in s["by_open_loop_miss"]]
    return lines + ["", "The closed loop's hit rate by how far the target ended from the first plan's aim (the open loop's miss): "
            + "; ".join(parts) + "."]


def bench_lines(b: dict) -> list[str]:
    out = []
    for kick, f in b["kicks"].items():
        line = (f"Benchmark ({kick}, `scripts/bench_replan.py`, load average {b['load_average_start'][0]:.1f} at the start, "
                f"{b['load_average_end'][0]:.1f} at the end): real-time iteration CPU p50 {f['rti_cpu_ms']['p50']:.2f} ms, "
                f"p99 {f['rti_cpu_ms']['p99']:.2f} ms (wall {f['rti_wall_ms']['p50']:.2f} / {f['rti_wall_ms']['p99']:.2f} ms); "
                f"the full re-solve {f['full_over_rti_median_cpu']:.0f}x more CPU per step (median)")
        if "dompc_cpu_ms" in f:
            line += (f"; the do-mpc peer CPU p50 {f['dompc_cpu_ms']['p50']:.1f} ms, p99 {f['dompc_cpu_ms']['p99']:.1f} ms: "
                     f"{f['dompc_over_rti_median_cpu']:.1f}x the real-time iteration's median, in the same run "
                     f"(do-mpc's kick missed by {1e3 * f['dompc_miss_m']:.0f} mm)")
        out.append(line + ".")
    return out


def targets_table(figures: dict) -> list[str]:
    """The issue's targets beside what the figures above measured."""
    fj, rh, st, b = (figures.get(k) for k in ("front_jump", "roundhouse_jump", "front_random", "bench"))
    sp = figures.get("front_random_position")
    rows = ["| target (issue 21) | measured | met |", "|---|---|---|"]
    if fj:
        p99 = fj["cpu_ms"]["p99"]
        bench = b["kicks"].get("front") if b else None
        extra = f"; benchmark run CPU p99 {bench['rti_cpu_ms']['p99']:.2f} ms, wall {bench['rti_wall_ms']['p99']:.2f} ms" if bench else ""
        rows.append(f"| front kick, 5 ms period: p99 ≤ 5 ms | CPU p99 {p99:.2f} ms, wall p99 {fj['latency_ms']['p99']:.2f} ms "
                    f"(replan.json){extra} | {'in CPU time' if p99 <= 5 else 'no'}"
                    f"{'; wall time only when the load allows' if p99 <= 5 and fj['latency_ms']['p99'] > 5 else ''} |")
    if rh:
        p99 = rh["cpu_ms"]["p99"]
        rows.append(f"| roundhouse, 10 ms period: p99 ≤ 10 ms | CPU p99 {p99:.2f} ms, wall p99 {rh['latency_ms']['p99']:.2f} ms "
                    f"| {'in CPU time' if p99 <= 10 else 'no'}"
                    f"{'; wall time only when the load allows' if p99 <= 10 and rh['latency_ms']['p99'] > 10 else ''} |")
    if b and "front" in b["kicks"] and "dompc_over_rti_median_cpu" in b["kicks"]["front"]:
        r = b["kicks"]["front"]["dompc_over_rti_median_cpu"]
        rows.append(f"| ≥ 5x faster per step than do-mpc | {r:.1f}x (median CPU, same run) | {'yes' if r >= 5 else 'no'} |")
    if fj:
        ok = fj["miss_m"] <= 0.01 and fj["open_loop"]["miss_m"] >= 0.05
        rows.append(f"| front jump: closed ≤ 1 cm, open ≥ 5 cm | {_mm(fj['miss_m'])}, {_mm(fj['open_loop']['miss_m'])} | {'yes' if ok else 'no'} |")
        ratio = fj["offline_optimum"]["toe_speed_ratio"]
        rows.append(f"| front jump: toe speed within 5 % of the offline optimum | {100 * ratio:.1f} % | {'yes' if ratio >= 0.95 else 'no'} |")
        rows.append(f"| strength limits honoured at the plant's states | front jump: {_limits(fj)}"
                    + (f"; roundhouse: {_limits(rh)}" if rh else "")
                    + (f"; random study: {100 * st['limits_honoured_rate']:.1f} % of the runs" if st else "")
                    + f" | {'yes' if fj['limits_honoured'] and (not rh or rh['limits_honoured']) and (not st or st['limits_honoured_rate'] == 1) else 'no'} |")
    if st:
        rows.append(f"| front random, {st['runs']} runs: hit rate ≥ 95 % | {100 * st['hit_rate']:.1f} % (open loop "
                    f"{100 * st['open_loop']['hit_rate']:.1f} %; at the target last seen {100 * st['hit_rate_if_at_last_seen']:.1f} %"
                    + (f"; the target out of the leg's reach in {100 * st['out_of_reach_rate']:.1f} % of the runs, "
                       f"{100 * st['hit_rate_within_reach']:.1f} % hits within reach"
                       + (f" ({st['runs_within_reach']} runs)" if "runs_within_reach" in st else "")
                       if st.get("hit_rate_within_reach") is not None else "")
                    + (f"; before the aim within reach and the time reserve {100 * figures['front_random_before']['hit_rate']:.1f} %"
                       if "front_random_before" in figures else "")
                    + ") "
                    f"| {'yes' if st['hit_rate'] >= 0.95 else 'no'}"
                    + (f"; within reach {'yes' if st['hit_rate_within_reach'] >= 0.95 else 'no'}"
                       if st.get("runs_within_reach") else "") + " |")
    if sp:
        rows.append(f"| the same with the rough target (OU position), {sp['runs']} runs | {100 * sp['hit_rate']:.1f} % (open loop "
                    f"{100 * sp['open_loop']['hit_rate']:.1f} %; at the target last seen {100 * sp['hit_rate_if_at_last_seen']:.1f} %) "
                    f"| {'yes' if sp['hit_rate'] >= 0.95 else 'no'} |")
    return rows


def render(figures: dict) -> str:
    lines = [BEGIN, ""]
    for key, name in (("front_jump", "Front kick, target 10 cm up at t = 0.2 s"),
                      ("roundhouse_jump", "Roundhouse kick, target 10 cm up at t = 0.2 s")):
        if key in figures:
            lines += kick_table(name, figures[key]) + [""]
    if "bench" in figures:
        lines += bench_lines(figures["bench"]) + [""]
    for key, name in STUDIES:
        if key in figures:
            lines += study_table(figures[key], name) + [""]
            if key == "front_random":
                for other, what in VARIANTS:
                    if other in figures:
                        lines += before_lines(figures[other], what) + [""]
    lines += ["Against the issue's targets:", ""] + targets_table(figures) + [""]
    return "\n".join(lines + [END])


def replace_block(text: str, block: str) -> str:
    pattern = re.compile(re.escape(BEGIN) + ".*?" + re.escape(END), re.S)
    if not pattern.search(text):
        raise SystemExit(f"{DOC}: no {BEGIN} ... {END} block")
    return pattern.sub(lambda _: block, text)


def collect(args) -> dict:
    figures = {}
    for key, folder, config, name in (("front_jump", args.front, "configs/replan_front_jump.toml", "replan.json"),
                                      ("roundhouse_jump", args.roundhouse, "configs/replan_roundhouse_jump.toml", "replan.json"),
                                      ("front_random", args.study, "configs/replan_front_random.toml", "replan_study.json"),
                                      ("front_random_position", args.study_position, "configs/replan_front_random_position.toml",
                                       "replan_study.json"),
                                      ("front_random_before", args.study_before, "configs/replan_front_random.toml",
                                       "replan_study.json"),
                                      ("front_random_iter50", args.study_iter50, "configs/replan_front_random.toml",
                                       "replan_study.json")):
        path = Path(folder) / name
        if path.exists():
            figures[key] = {"config": config, **json.loads(path.read_text())}
            if (path.parent / "runs.csv").exists():
                figures[key]["by_open_loop_miss"] = by_distance(path.parent / "runs.csv", figures[key]["hit_radius_m"])
        else:
            print(f"missing {path}: its table is left out", file=sys.stderr)
    if Path(args.bench).exists():
        figures["bench"] = json.loads(Path(args.bench).read_text())
    return figures


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--front", default=str(ROOT / "results" / "replan_front_jump"))
    parser.add_argument("--roundhouse", default=str(ROOT / "results" / "replan_roundhouse_jump"))
    parser.add_argument("--study", default=str(ROOT / "results" / "replan_front_random"))
    parser.add_argument("--study-position", default=str(ROOT / "results" / "replan_front_random_position"))
    parser.add_argument("--study-before", default=str(ROOT / "results" / "replan_front_random_before"),
                        help="the random study run by the controller before the aim within reach and the time reserve")
    parser.add_argument("--study-iter50", default=str(ROOT / "results" / "replan_front_random_iter50"),
                        help="the random study with replan.hpipm = { iter_max = 50 }")
    parser.add_argument("--bench", default=str(ROOT / "results" / "bench_replan.json"))
    parser.add_argument("--write", action="store_true", help="keep the figures in docs/replan_figures.json, rewrite the doc's block")
    args = parser.parse_args(argv)
    figures = collect(args)
    block = render(figures)
    print(block)
    if args.write:
        FIGURES.write_text(json.dumps(figures, indent=1, ensure_ascii=False) + "\n")
        DOC.write_text(replace_block(DOC.read_text(), block))
    return 0


if __name__ == "__main__":
    sys.exit(main())
