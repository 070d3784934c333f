"""The Markdown summary and per-problem table of a sweep (rows as written to sweep.csv)."""

from __future__ import annotations

import math
import statistics
from collections import defaultdict

GAP_TOL_PCT = 0.1
FEASIBLE_TOL = 1e-6

COLD = ["sqp-cold", "sqp-guess", "ipopt", "casadi-sqpmethod", "slsqp", "dp-fine", "dp-oracle"]
WARM = ["sqp-warm", "ipopt-warm"]


def _fmt_ms(t):
    return "–" if not math.isfinite(t) else (f"{1e3 * t:.1f}" if t < 1 else f"{1e3 * t:.0f}")


def _gap(r):
    if r is None:
        return "–"
    g = f"{r['gap_pct']:+.2f}" if abs(r["gap_pct"]) >= 0.005 else "0"
    if r["violation"] > FEASIBLE_TOL:
        g += "ⁱ"  # infeasible
    return g


def summary(rows, wall_s=None):
    by = defaultdict(dict)
    for r in rows:
        key = (r["n_steps"], r["map"], r["vehicle"], r["distance_m"], r["avg_speed_mps"], r["problem"])
        by[key][r["solver"]] = r
    cold = {k[:5]: v for k, v in by.items() if k[5] == "cold"}
    warm = {k[:5]: v for k, v in by.items() if k[5] == "warm"}
    out = []
    w = out.append
    n = len(cold)

    def within(s, table):
        ok = [p for p in table.values() if s in p and p[s]["gap_pct"] <= GAP_TOL_PCT and p[s]["violation"] <= FEASIBLE_TOL]
        have = [p for p in table.values() if s in p]
        return len(ok), len(have)

    w(f"Problems: {n} cold (and as many warm re-plans after a 0.1 s shift)"
      + (f"; whole sweep {wall_s / 60:.0f} min." if wall_s else "."))
    w("")
    w("| solver | problems | within 0.1 % of best | feasible (1e-6) | median gap % | worst gap % | median time ms |")
    w("|---|---:|---:|---:|---:|---:|---:|")
    for s, table in [(s, cold) for s in COLD] + [(s, warm) for s in WARM]:
        rs = [p[s] for p in table.values() if s in p]
        if not rs:
            continue
        k, m = within(s, table)
        feas = sum(r["violation"] <= FEASIBLE_TOL for r in rs)
        gaps = [r["gap_pct"] for r in rs]
        times = [r["median_time_s"] for r in rs]
        w(f"| {s} | {m} | {k} | {feas} | {statistics.median(gaps):.3f} | {max(gaps):.2f} | "
          f"{_fmt_ms(statistics.median(times))} |")
    w("")

    def ratios(peer, peer_table, ours, ours_table):
        rs = []
        for key, p in peer_table.items():
            if peer in p and ours in ours_table.get(key, {}):
                rs.append(p[peer]["median_time_s"] / ours_table[key][ours]["median_time_s"])
        return rs

    w("| time ratio (peer time / ours), same problems | median | worst (smallest) | best | ≥ 20× |")
    w("|---|---:|---:|---:|---:|")
    for label, peer, pt, ours, ot in [
        ("IPOPT cold / our SQP cold", "ipopt", cold, "sqp-cold", cold),
        ("IPOPT cold / our SQP warm", "ipopt", cold, "sqp-warm", warm),
        ("IPOPT warm / our SQP warm", "ipopt-warm", warm, "sqp-warm", warm),
        ("IPOPT cold / our SQP from the same guess", "ipopt", cold, "sqp-guess", cold),
        ("sqpmethod / our SQP cold", "casadi-sqpmethod", cold, "sqp-cold", cold),
        ("SLSQP / our SQP cold", "slsqp", cold, "sqp-cold", cold),
    ]:
        rs = ratios(peer, pt, ours, ot)
        if rs:
            w(f"| {label} | {statistics.median(rs):.2f} | {min(rs):.2f} | {max(rs):.1f} | "
              f"{sum(r >= 20 for r in rs)}/{len(rs)} |")
    w("")
    w("Per problem: energy of the best solution found (kWs), each solver's gap to it (%; ⁱ = infeasible "
      "beyond 1e-6), our median times (ms) and each peer's time over ours (×).")
    w("")
    w("| N | map | veh | case | best kWs | ours cold | ours same guess | IPOPT | sqpmethod | SLSQP | DP oracle "
      "| ours cold ms | IPOPT × | SLSQP × | warm best kWs | ours warm | IPOPT warm | ours warm ms | IPOPT warm × |")
    w("|" + "---|" * 4 + "---:|" * 15)
    for key in sorted(cold, key=lambda k: (k[0], k[1], k[2], k[4], k[3])):
        p, q = cold[key], warm.get(key, {})
        nn, m, v, d, s = key
        best = min(r["energy_kws"] for r in p.values() if r["violation"] <= FEASIBLE_TOL and r["solver"] != "initial-guess")
        wbest = min((r["energy_kws"] for r in q.values() if r["violation"] <= FEASIBLE_TOL and r["solver"] != "initial-guess"), default=float("nan"))

        def ratio(r):
            return f"{r['time_ratio_to_ours']:.1f}" if r else "–"

        w(f"| {nn} | {m} | {v[-1]} | {d:g} m @ {s:g} | {best:.2f} | {_gap(p.get('sqp-cold'))} | {_gap(p.get('sqp-guess'))} "
          f"| {_gap(p.get('ipopt'))} | {_gap(p.get('casadi-sqpmethod'))} | {_gap(p.get('slsqp'))} | {_gap(p.get('dp-oracle'))} "
          f"| {_fmt_ms(p['sqp-cold']['median_time_s'])} | {ratio(p.get('ipopt'))} | {ratio(p.get('slsqp'))} "
          f"| {wbest:.2f} | {_gap(q.get('sqp-warm'))} | {_gap(q.get('ipopt-warm'))} "
          f"| {_fmt_ms(q['sqp-warm']['median_time_s']) if 'sqp-warm' in q else '–'} | {ratio(q.get('ipopt-warm'))} |")
    return "\n".join(out) + "\n"


if __name__ == "__main__":
    import csv
    import sys

    def num(x):
        try:
            return float(x)
        except ValueError:
            return x

    with open(sys.argv[1]) as f:
        rows = [{k: (num(v) if k not in ("vehicle", "map", "problem", "solver", "status") else v) for k, v in r.items()}
                for r in csv.DictReader(f)]
    for r in rows:
        r["n_steps"] = int(r["n_steps"])
    print(summary(rows), end="")
