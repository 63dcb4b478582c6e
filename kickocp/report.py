"""Every printed summary: what the CLI shows of a result, of whichever kind.

Results are data (:class:`kickocp.result.Result`: summary and arrays); this module alone turns
them into text, so a direct, indirect, coarse-started, multi-start or simulation summary is
formatted in one place. The texts are pinned by tests (tests/test_report.py).
"""

from __future__ import annotations

import math

from .result import Result


def summary_text(result: Result) -> str:
    """The few lines the CLI prints for ``result`` (any kind)."""
    s = result.summary
    if s.get("status") == "simulated" or "torque_input" in s:
        return simulation_text(result)
    if "shooting_residual" in s:
        lines = _headline(result) + _indirect_lines(s)
    else:
        lines = _headline(result) + _direct_lines(s)
    lines += _warm_start_line(s)
    # A failed result: its failure and diagnostics only. The last iterate of a solver that did not
    # converge has no figures to report and no second-order verdict (its multipliers are not a
    # KKT point's); a converged solve that failed verification keeps the certificate, a diagnostic.
    verified_only = str(s.get("message", "")).startswith("verification failed")
    if not result.solved and not verified_only:
        return "\n".join(lines + _failed_starts_line(s))
    if "verdict" in s.get("second_order", {}):
        lines += _second_order_lines(s)
    if not result.solved:
        return "\n".join(lines + _failed_starts_line(s))
    if "kick" in s:  # an athlete kick's figures (docs/model.md §7)
        lines += kick_lines(s["kick"]) + sensitivity_lines(s)
    lines += discretisation_lines(s)  # any config with [mesh] refine (kickocp.mesh_levels)
    if s.get("local_optima"):
        lines += _multistart_lines(s)
    return "\n".join(lines)


def _si(s: dict) -> bool:
    """Whether the problem is in SI units (the athlete kicks); the thesis's kicks are dimensionless."""
    return str(s.get("problem", "")).startswith("athlete_")


def _warm_start_line(s: dict) -> list[str]:
    """How ``--init`` started the solve (kickocp.direct: ``warm_start``)."""
    how = s.get("warm_start")
    if how is None:
        return []
    return [{"primal-dual": "  started from the --init result's primal and dual solution (same NLP)",
             "primal": "  started from the --init result's trajectory (another NLP: its multipliers do not apply)",
             "primal after primal-dual failed": "  started from the --init result's trajectory"
             " (its primal-dual solution did not converge here)"}.get(how, f"  started from --init: {how}")]


def _failed_starts_line(s: dict) -> list[str]:
    starts = s.get("starts")
    if not starts:
        return []
    return [f"  {len(starts)} starts, none solved ({'; '.join(e['start'] + ': ' + e['status'] for e in starts)})"]


def kick_lines(k: dict) -> list[str]:
    """The athlete kicks' figures (summary key ``kick``), for the printed summary."""
    along = f" ({k['toe_speed_along_strike']:.3f} along the strike)" if "toe_speed_along_strike" in k else ""
    use = "  ".join(f"{name} {value:.2f}" for name, value in k["limit_use"].items())
    return [f"  toe {k['toe_speed_at_target']:.3f} m/s at the target{along} at t = {k['time_of_impact']:.4f} s;"
            f" peak {k['peak_toe_speed']:.3f} m/s",
            f"  peak hip speed {k['peak_hip_speed']:.2f} rad/s, knee extension {k['peak_knee_extension_speed']:.2f} rad/s;"
            f" knee at impact {k['knee_extension_at_impact_percent']:.1f} % of full extension",
            f"  peak use of the torque limits (1 = on the limit): {use}"]


def discretisation_lines(s: dict) -> list[str]:
    """The converged solve's error bars (summary key ``discretisation_error``, kickocp.mesh_levels)."""
    e = s.get("discretisation_error")
    if not e:
        return []
    levels = ", ".join(str(level["N"]) for level in e["levels"])
    bars = []
    for name, label, unit, digits in (("toe_speed_at_target", "toe", "m/s", 4), ("toe_speed_along_strike", "along the strike", "m/s", 4),
                                      ("final_time", "t1", "s", 6), ("cost", "cost", "", 7)):
        if name in e:
            bars.append(f"{label} {e[name]['value']:.{digits}f} ± {e[name]['error']:.{digits}f}{' ' + unit if unit else ''}")
    state = "within" if e["converged"] else "NOT within"
    return [f"  discretisation error ({state} mesh.tolerance {e['tolerance']:g}, meshes N = {levels}): " + ", ".join(bars)]


def sensitivity_lines(s: dict) -> list[str]:
    """The strength sensitivities (summary key ``sensitivities``, kickocp.athlete_sensitivity), ranked."""
    sens = s.get("sensitivities")
    if not sens:
        return []
    lines = [f"  what the {sens['figure'].replace('_', ' ')} hinges on ({sens['unit']} strength, envelope theorem):"]
    for row in sens["parameters"]:
        # + 0.0: a figure that rounds to zero prints +0.00000, not -0.00000
        lines.append(f"    {row['parameter']:<40} {round(row['figure_per_percent'], 5) + 0.0:+.5f}")
    return lines


def _headline(result: Result) -> list[str]:
    s = result.summary
    return [
        f"{s['problem']} by {s['method_description']}: {s['status'].upper()}"
        + ("" if result.solved else f" ({s['message']})"),
        ("  " if result.solved else "  last iterate: ")
        + f"cost {s['cost']:.10g}   final time t1 = {s['final_time']:.6g}" + (" s" if _si(s) else ""),
    ]


def _unit_norm(s: dict) -> str:
    return f"   max unit-norm error {s['max_unit_norm_error']:.2e}" if "max_unit_norm_error" in s else ""


def _indirect_lines(s: dict) -> list[str]:
    return [
        f"  boundary residual {s['boundary_residual']:.2e}   shooting residual {s['shooting_residual']:.2e}"
        f"   max |H| {s['max_hamiltonian']:.2e}" + _unit_norm(s),
        *_conjugate_line(s),
        f"  direct cost {s['direct_cost']:.10g}   Newton iterations {s['newton_iterations']}"
        f"   solve {s['solve_time_s']:.2f} s",
    ]


def _conjugate_line(s: dict) -> list[str]:
    """The first conjugate time (kickocp.indirect.conjugate); absent from older results."""
    if "conjugate_time" not in s:
        return []
    t = s["conjugate_time"]
    text = (f"{t:.6g}" if t is not None else
            "not computed" if str(s.get("conjugate_test", "")).startswith("not computed") else "none")
    return [f"  first conjugate time in (0, t1): {text}"]


def _direct_lines(s: dict) -> list[str]:
    lines = [
        f"  boundary residual {s['boundary_residual']:.2e}   max defect {s['max_defect']:.2e}" + _unit_norm(s),
        f"  iterations {s['iterations']}   build {s['build_time_s']:.2f} s   solve {s['solve_time_s']:.2f} s",
    ]
    if str(s.get("message", "")).startswith("Newton re-solve"):
        lines.append(f"  {s['message']}; no Ipopt call")
    elif isinstance(s.get("newton_tried"), dict):
        tried = s["newton_tried"]
        lines.append(f"  Newton's method from the warm start stopped after {tried.get('steps', 0)} steps"
                     f" ({tried.get('reason', 'not converged')}); Ipopt solved from that start")
    if "coarse_start" in s:
        c = s["coarse_start"]
        lines.append(f"  started from its N = {c['N']} solution ({c['iterations']} iterations; included in the times)"
                     if c.get("status", "solved") == "solved" else
                     f"  its N = {c['N']} coarse start failed ({c['iterations']} iterations, included in the times): solved from the guess")
    return lines


def _multistart_lines(s: dict) -> list[str]:
    units = (" [s]", " [rad/s]") if _si(s) else ("", "")
    # The roundhouse's activation formulation lists its starts' optima in the torque formulation (kickocp.athlete_starts).
    where = f" in the {s['starts_formulation']} formulation" if s.get("starts_formulation") else ""
    levels = (s.get("discretisation_error") or {}).get("levels") or []
    if len(levels) > 1 and "N" in levels[0]:  # the strategy ran on the first mesh; the headline is the finest's
        where += f" on the first mesh, N = {levels[0]['N']}"
    lines = [f"  {len(s['starts'])} starts, best {s['best_start']!r}; distinct optima{where}"
             f" (cost, t1{units[0]}, final knee rate{units[1]}):"]
    # A rate on its bound n(t1) >= 0 to the verification's tolerance (Ipopt returns -1e-8) is
    # listed as on it, marked; summary.json keeps the value.
    for o in s["local_optima"]:
        lines.append(f"    {o['cost']:.10g}  {o['final_time']:.6g}  "
                     f"{'0*' if o.get('knee_rate_at_bound') else format(o['final_knee_rate'], '.6g')}  from {', '.join(o['starts'])}")
        if o.get("description"):  # the athlete kicks' (kickocp.athlete_starts)
            lines.append(f"      {o['description']}")
    if any(o.get("knee_rate_at_bound") for o in s["local_optima"]):
        lines.append("    * on its bound n(t1) >= 0, to verify.constraint_tol (the value is in summary.json)")
    return lines


#: What a verdict that is no plain "strict local minimum" means, printed with it (docs/direct.md).
VERDICT_MEANINGS = {"degenerate": "not a saddle, but the cost is flat to second order along some feasible"
                                  " direction, so a strict minimum is not certified"}


def _second_order_lines(s: dict) -> list[str]:
    """The second-order certificate (kickocp.second_order) and the saddles escaped (kickocp.escape)."""
    so = s["second_order"]
    meaning = VERDICT_MEANINGS.get(so["verdict"], "")
    if "min_eigenvalue" not in so:
        lines = [f"  second order: {so['verdict']}" + (f" ({meaning})" if meaning else "")]
    else:
        lines = [f"  second order: {so['verdict']} ({meaning + ': ' if meaning else ''}"
                 f"min reduced-Hessian eigenvalue {so['min_eigenvalue']:.3g},"
                 f" {so['negative_directions']} negative directions, {so['time_s']:.2f} s)"]
    lines += [f"  escaped a saddle at cost {e['cost']:.10g} (t1 = {e['final_time']:.6g}, eigenvalue {e['min_eigenvalue']:.3g}):"
              f" step {e['step']:g} x {e['sign']:+d}, re-solved to cost {e['reached_cost']:.10g}"
              for e in s.get("escaped_saddles", [])]
    return lines


def start_line(name: str, result: Result) -> str:
    """One start of a multi-start, printed as it finishes."""
    return f"  start {name}: {result.status} cost {result.cost:.10g} t1 {result.final_time:.6g}"


def simulation_text(result: Result) -> str:
    s = result.summary
    lines = [
        f"{s['problem']} simulated by {s['method_description']}: {s['status'].upper()}"
        + ("" if s["status"] == "simulated" else f" ({s['message']})"),
        f"  {s['torque_input']}, t in [0, {s['final_time']:.6g}], {s['steps']} steps, {s['wall_time_s']:.2f} s",
        f"  max |energy error| {s['energy_error_max']:.2e}   max ||w| - 1| {s['unit_norm_error_max']:.2e}",
    ]
    if "terminal_miss" in s:
        lines.append(f"  terminal miss {s['terminal_miss']:.2e}   max deviation at the solution's nodes "
                     f"{s.get('node_deviation_max', math.nan):.2e}")
    return "\n".join(lines)


def written_line(folder, alias=None, pointed=False) -> str:
    """Where a run wrote; ``alias``: the short name ``results/<config>`` meant to point there
    (kickocp.folders), and whether it now does (a foreign folder in its place is left alone)."""
    line = f"  written to {folder}/" + (f" ({alias} points to it)" if alias is not None and pointed else "")
    if alias is not None and not pointed:  # never leave the short name silently on another run
        line += f"\n  {alias} is not a kickocp result or link: left as is, not pointed here"
    return line
