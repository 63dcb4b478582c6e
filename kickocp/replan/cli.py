"""The ``kickocp replan`` command's body: run, write, print the headline figures (with units)."""

from __future__ import annotations

from pathlib import Path

from .run import replan

EXIT_OK = 0


def headline(figures: dict) -> list[str]:
    if "hit_rate" in figures:
        lines = [f"{figures['runs']} runs, target {figures['target_motion']}: closed-loop hit rate "
                 f"{100 * figures['hit_rate']:.1f} % (open loop {100 * figures['open_loop']['hit_rate']:.1f} %) "
                 f"within {1e3 * figures['hit_radius_m']:.0f} mm",
                 f"miss p50 / p95: closed {1e3 * figures['miss_m']['p50']:.2f} / {1e3 * figures['miss_m']['p95']:.2f} mm, "
                 f"open {1e3 * figures['open_loop']['miss_m']['p50']:.1f} / {1e3 * figures['open_loop']['miss_m']['p95']:.1f} mm"]
        return lines
    lines = [f"closed loop ({figures['replans']} re-plans): miss {1e3 * figures['miss_m']:.2f} mm, toe speed "
             f"{figures['toe_speed']:.3f} m/s ({100 * figures['offline_optimum']['toe_speed_ratio']:.1f} % of the offline "
             f"optimum for the final target), limits honoured: {'yes' if figures['limits_honoured'] else 'no'}",
             f"latency per period: p50 {figures['latency_ms']['p50']:.2f} ms, p99 {figures['latency_ms']['p99']:.2f} ms, "
             f"max {figures['latency_ms']['max']:.2f} ms (feedback p99 {figures['feedback_ms']['p99']:.2f} ms)",
             f"open loop: miss {1e3 * figures['open_loop']['miss_m']:.2f} mm, toe speed {figures['open_loop']['toe_speed']:.3f} m/s"]
    if "full_resolve" in figures:
        f = figures["full_resolve"]
        lines.append(f"full re-solve: miss {1e3 * f['miss_m']:.2f} mm, toe speed {f['toe_speed']:.3f} m/s, "
                     f"latency p50 {f['latency_ms']['p50']:.1f} ms, p99 {f['latency_ms']['p99']:.1f} ms")
    return lines


def run_command(cfg: dict, config_path, out, runs, workers, quiet: bool) -> int:
    out = Path(out) if out else Path("results") / Path(config_path).stem
    figures = replan(cfg, out=out, runs=runs, workers=workers)
    if not quiet:
        for line in headline(figures):
            print(line)
        print(f"written: {out}/")
    return EXIT_OK
