"""Benchmark of the project's SQP against established nonlinear solvers.

For every problem of the sweep, `speed-advisor bench-solve` writes the discretized
problem (the `export` document), the common initial guess and our solutions with their
in-process times. This script solves the same problem with CasADi + IPOPT, CasADi's
sqpmethod and SciPy SLSQP from the same initial guess, re-evaluates every solution with
`speed-advisor evaluate` (one energy model for all) and writes a CSV and a Markdown
table. Run it through `benches/peers/run`, which makes the virtual environment.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np
from scipy.optimize import minimize

MAPS = ["type1", "type2", "type3", "type4", "type5", "loss-leaf"]
VEHICLES = ["type1", "type2"]
# The paper's five segment cases (src/study.rs, SEGMENTS): (average speed m/s, distance m).
SEGMENTS = [(7.0, 210.0), (7.0, 350.0), (7.0, 700.0), (7.0, 2100.0), (10.0, 2100.0)]
STEPS = [100, 300]

FEASIBLE_TOL = 1e-6  # a solution counts only if every constraint holds to this


# --------------------------------------------------------------------------- model


def smoothstep(x):
    u = ca.fmin(ca.fmax(x, 0.0), 1.0)
    return u * u * (3.0 - 2.0 * u)


class Nlp:
    """The exported problem as a CasADi NLP.

    Variables: the node speeds v_0..v_N (v_0 and v_N fixed by their bounds) and, on an
    efficiency map, one epigraph variable s_n per step with s_n >= E_n/eta_n and
    s_n >= eta_n*E_n (the exact form of eq. 10's kink). Objective: sum of s_n (map) or
    of E_n + P_loss*dt (loss model), in kJ.
    """

    def __init__(self, prob: dict):
        trip, veh, con, pt = prob["trip"], prob["vehicle"], prob["constraints"], prob["powertrain"]
        if prob["penalty"]["fraction"] != 0.0:
            raise ValueError("the benchmark covers problems without transient penalty")
        n = trip["n_steps"]
        dt = trip["dt_s"]
        self.n, self.dt = n, dt
        self.distance = trip["distance_m"]
        self.v0 = trip["v0_mps"]
        self.v_max = con["v_max_mps"]
        lo, hi = con["step_bounds_mps"]
        env = con["motor_envelope"]
        m_eff = veh["effective_mass_kg"]
        c_d = veh["drag_coefficient_n_per_mps2"]
        f_road = veh["road_load_n"]
        k_omega = veh["omega_per_speed_rad_per_m"]
        r_over_g = veh["wheel_radius_m"] / veh["gear_ratio"]
        ramp = prob["road_load_ramp_mps"]
        self.is_map = pt["kind"] == "efficiency_map"
        w_max, t_max = pt["omega_max_rad_s"], pt["torque_max_nm"]
        grid = pt["grid"]

        v = ca.SX.sym("v", n + 1)
        va, vb = v[:-1], v[1:]
        vbar = 0.5 * (va + vb)
        acc = (vb - va) / dt
        chi = smoothstep(vbar / ramp)
        force = m_eff * acc + c_d * vbar**2 + chi * f_road
        e_wheel = 0.5 * m_eff * (vb**2 - va**2) + c_d * vbar**3 * dt + chi * f_road * vbar * dt
        omega = k_omega * vbar
        torque = force * r_over_g
        wc = ca.fmin(ca.fmax(omega, 0.0), w_max)
        tc = ca.fmin(ca.fmax(torque, -t_max), t_max)

        g = [ca.sum1(vbar) * dt - self.distance, vb - va]
        lbg = [np.zeros(1), np.full(n, lo)]
        ubg = [np.zeros(1), np.full(n, hi)]
        # Motor envelope.
        g += [torque, torque * omega]
        lbg += [np.full(n, -env["regen_torque_nm"]), np.full(n, -env["regen_power_w"])]
        ubg += [np.full(n, env["peak_torque_nm"]), np.full(n, env["peak_power_w"])]

        if self.is_map:
            eta_grid = np.asarray(grid["eta"])  # [i][j] at (omega[i], torque[j])
            interp = ca.interpolant(
                "eta", "bspline", [grid["omega_rad_s"], grid["torque_nm"]], eta_grid.ravel(order="F")
            )
            floor = pt["eta_floor"]
            eta = ca.vertcat(*[ca.fmin(ca.fmax(interp(ca.vertcat(wc[k], tc[k])), floor), 1.0) for k in range(n)])
            s = ca.SX.sym("s", n)
            x = ca.vertcat(v, s)
            g += [s - e_wheel / eta, s - eta * e_wheel]
            lbg += [np.zeros(n), np.zeros(n)]
            ubg += [np.full(n, np.inf), np.full(n, np.inf)]
            f = ca.sum1(s) / 1e3
            self.step_cost = ca.Function("cost", [v], [ca.fmax(e_wheel / eta, eta * e_wheel)])
        else:
            c = pt["loss_coefficients"]
            p_loss = (
                c["copper_w_per_nm2"] * tc**2
                + c["hysteresis_w_per_rad_s"] * wc
                + c["eddy_w_per_rad_s2"] * wc**2
                + c["friction_torque_nm"] * wc
                + c["constant_w"]
            )
            x = v
            f = ca.sum1(e_wheel + p_loss * dt) / 1e3
            self.step_cost = None
        self.x = x
        self.nx = x.shape[0]
        self.f = f
        self.g = ca.vertcat(*g)
        self.lbg = np.concatenate(lbg)
        self.ubg = np.concatenate(ubg)
        lbv = np.zeros(n + 1)
        ubv = np.full(n + 1, self.v_max)
        lbv[0] = ubv[0] = self.v0
        lbv[n] = ubv[n] = 0.0
        if self.is_map:
            self.lbx = np.concatenate([lbv, np.full(n, -np.inf)])
            self.ubx = np.concatenate([ubv, np.full(n, np.inf)])
        else:
            self.lbx, self.ubx = lbv, ubv
        self.nlp = {"x": x, "f": f, "g": self.g}

    def x0(self, speeds) -> np.ndarray:
        v = np.clip(np.asarray(speeds, float), self.lbx[: self.n + 1], self.ubx[: self.n + 1])
        if not self.is_map:
            return v
        s = np.asarray(self.step_cost(v)).ravel()
        return np.concatenate([v, s + 1e-6 * np.abs(s)])

    def speeds(self, x) -> list[float]:
        v = np.asarray(x, float).ravel()[: self.n + 1]
        v = np.clip(v, 0.0, None)
        v[0] = self.v0
        v[-1] = 0.0
        return v.tolist()


# --------------------------------------------------------------------------- peers


def median_time(runs: int, budget_s: float, solve):
    """Runs `solve()` up to `runs` times (stopping once `budget_s` is spent, at least
    once); returns (last result, list of wall times)."""
    times, out, total = [], None, 0.0
    while True:
        t0 = time.perf_counter()
        out = solve()
        dt = time.perf_counter() - t0
        times.append(dt)
        total += dt
        if len(times) >= runs or total >= budget_s:
            return out, times


def run_casadi(nlp: Nlp, plugin: str, opts: dict, x0, runs, budget):
    solver = ca.nlpsol("peer", plugin, nlp.nlp, opts)

    def solve():
        r = solver(x0=x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
        return r, solver.stats()

    (r, st), times = median_time(runs, budget, solve)
    status = st.get("return_status", "?")
    return {
        "speeds": nlp.speeds(r["x"]),
        "iterations": int(st.get("iter_count", -1)),
        "status": status if st.get("success") else f"failed: {status}",
        "times": times,
    }


IPOPT_OPTS = {
    "ipopt.print_level": 0,
    "print_time": False,
    "ipopt.tol": 1e-8,
    "ipopt.max_iter": 3000,
    "ipopt.max_wall_time": 60.0,
    "ipopt.sb": "yes",
}


def ipopt(nlp, x0, runs, budget):
    return run_casadi(nlp, "ipopt", IPOPT_OPTS, x0, runs, budget)


def sqpmethod(nlp, x0, runs, budget):
    opts = {
        "qpsol": "qrqp",
        "qpsol_options": {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": False},
        "convexify_strategy": "regularize",
        "max_iter": 50,
        "print_header": False,
        "print_iteration": False,
        "print_status": False,
        "print_time": False,
        "error_on_fail": False,
    }
    return run_casadi(nlp, "sqpmethod", opts, x0, runs, budget)


class _TimeUp(Exception):
    pass


def slsqp(nlp, x0, runs, budget, time_cap_s, max_iter):
    fg = ca.Function("fg", [nlp.x], [nlp.f, ca.gradient(nlp.f, nlp.x)])
    gj = ca.Function("gj", [nlp.x], [nlp.g, ca.jacobian(nlp.g, nlp.x)])
    lbg, ubg = nlp.lbg, nlp.ubg
    eq = np.isfinite(lbg) & np.isfinite(ubg) & (lbg == ubg)
    lo = np.isfinite(lbg) & ~eq
    hi = np.isfinite(ubg) & ~eq

    def fun(x):
        f, gr = fg(x)
        return float(f), gr.full().ravel()

    cache = {"x": None}

    def g_and_j(x):
        if cache["x"] is None or not np.array_equal(cache["x"], x):
            gv, jv = gj(x)
            cache.update(x=np.array(x), g=gv.full().ravel(), j=jv.full())
        return cache["g"], cache["j"]

    def cons_eq(x):
        return (g_and_j(x)[0] - lbg)[eq]

    def jac_eq(x):
        return g_and_j(x)[1][eq]

    def cons_in(x):
        gv = g_and_j(x)[0]
        return np.concatenate([(gv - lbg)[lo], (ubg - gv)[hi]])

    def jac_in(x):
        j = g_and_j(x)[1]
        return np.vstack([j[lo], -j[hi]])

    bounds = [(None if not math.isfinite(a) else a, None if not math.isfinite(b) else b) for a, b in zip(nlp.lbx, nlp.ubx)]
    cons = [{"type": "eq", "fun": cons_eq, "jac": jac_eq}, {"type": "ineq", "fun": cons_in, "jac": jac_in}]

    def solve():
        t0 = time.perf_counter()
        state = {"x": np.array(x0), "nit": 0}

        def callback(xk):
            state["x"] = np.array(xk)
            state["nit"] += 1
            if time.perf_counter() - t0 > time_cap_s:
                raise _TimeUp

        try:
            r = minimize(fun, x0, jac=True, method="SLSQP", bounds=bounds, constraints=cons,
                         callback=callback, options={"maxiter": max_iter, "ftol": 1e-9})
            return r.x, int(r.nit), ("Solved" if r.success else f"failed: {r.message}")
        except _TimeUp:
            return state["x"], state["nit"], f"time cap {time_cap_s:g} s"

    (x, nit, status), times = median_time(runs, budget, solve)
    return {"speeds": nlp.speeds(x), "iterations": nit, "status": status, "times": times}


# --------------------------------------------------------------------------- evaluation


def violation(prob: dict, speeds) -> float:
    """Largest constraint violation, as `Problem::constraint_violation` defines it (m/s,
    m, m/s^2, or fraction of the envelope limit)."""
    trip, veh, con = prob["trip"], prob["vehicle"], prob["constraints"]
    v = np.asarray(speeds, float)
    dt = trip["dt_s"]
    lo, hi = con["step_bounds_mps"]
    env = con["motor_envelope"]
    dv = np.diff(v)
    vbar = 0.5 * (v[:-1] + v[1:])
    u = np.clip(vbar / prob["road_load_ramp_mps"], 0, 1)
    chi = u * u * (3 - 2 * u)
    force = veh["effective_mass_kg"] * dv / dt + veh["drag_coefficient_n_per_mps2"] * vbar**2 + chi * veh["road_load_n"]
    torque = force * veh["wheel_radius_m"] / veh["gear_ratio"]
    omega = veh["omega_per_speed_rad_per_m"] * vbar
    parts = [
        abs(v[0] - trip["v0_mps"]),
        abs(v[-1]),
        abs(np.sum(vbar) * dt - trip["distance_m"]),
        max(0.0, np.max(-v), np.max(v - con["v_max_mps"])),
        max(0.0, np.max((dv - hi) / dt), np.max((lo - dv) / dt)),
        max(0.0, np.max(torque / env["peak_torque_nm"] - 1), np.max(torque * omega / env["peak_power_w"] - 1),
            np.max(-torque / env["regen_torque_nm"] - 1)),
    ]
    parts.append(max(0.0, np.max(-torque * omega / env["regen_power_w"] - 1)))
    return float(max(parts))


def evaluate(exe: str, vehicle: str, map_: str, dt: float, speeds) -> float:
    """Battery energy of a profile by `speed-advisor evaluate`, J."""
    with tempfile.NamedTemporaryFile("w", suffix=".csv", delete=False) as f:
        f.write("time_s,speed_mps\n")
        for k, s in enumerate(speeds):
            f.write(f"{float(k * dt)!r},{max(float(s), 0.0)!r}\n")
        path = f.name
    try:
        out = subprocess.run([exe, "evaluate", "--vehicle", vehicle, "--map", map_, path, "--json"],
                             check=True, capture_output=True, text=True).stdout
    finally:
        os.unlink(path)
    return json.loads(out)["total_j"]


# --------------------------------------------------------------------------- sweep


COLUMNS = ["vehicle", "map", "distance_m", "avg_speed_mps", "n_steps", "problem", "solver", "energy_kws",
           "gap_pct", "violation", "iterations", "status", "median_time_s", "runs", "time_ratio_to_ours"]

# Each peer's time is compared with ours on the same problem: cold peers with our cold
# planner, warm ones with our warm re-plan.
OURS = {"cold": "sqp-cold", "warm": "sqp-warm"}


def solve_problem(args, exe, vehicle, map_, speed, dist, n):
    cmd = [exe, "bench-solve", "--vehicle", vehicle, "--map", map_, "--distance", str(dist),
           "--avg-speed", str(speed), "--steps", str(n), "--runs", str(args.runs),
           "--repeat-budget", str(args.repeat_budget)]
    doc = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
    rows = []
    for kind, block in (("cold", doc), ("warm", doc["warm"])):
        prob = block["problem"]
        nlp = Nlp(prob)
        x0 = nlp.x0(block["initial_guess"]["speeds_mps"])
        results = {}
        for s in block["solvers"]:
            results[s["solver"]] = {"speeds": s["speeds_mps"], "iterations": s["iterations"],
                                    "status": s["status"], "times": s["times_s"]}
        suffix = "" if kind == "cold" else "-warm"
        peers = {"ipopt" + suffix: lambda: ipopt(nlp, x0, args.runs, args.repeat_budget)}
        if kind == "cold" and n <= args.dense_peers_max_steps:
            peers["casadi-sqpmethod"] = lambda: sqpmethod(nlp, x0, 1, 0.0)
            if not args.no_slsqp:
                peers["slsqp"] = lambda: slsqp(nlp, x0, args.runs, args.repeat_budget,
                                               args.slsqp_time_cap, args.slsqp_max_iter)
        for name, solve in peers.items():
            try:
                results[name] = solve()
            except Exception as e:  # a peer that crashes is reported, the sweep goes on
                print(f"{name} failed: {e}", file=sys.stderr)
        results["initial-guess"] = {"speeds": block["initial_guess"]["speeds_mps"], "iterations": 0,
                                    "status": "-", "times": [float("nan")]}
        dt = prob["trip"]["dt_s"]
        for r in results.values():
            r["energy"] = evaluate(exe, vehicle, map_, dt, r["speeds"])
            r["violation"] = violation(prob, r["speeds"])
        feasible = [r["energy"] for name, r in results.items()
                    if r["violation"] <= FEASIBLE_TOL and name != "initial-guess"]
        best = min(feasible) if feasible else float("nan")
        t_ours = statistics.median(results[OURS[kind]]["times"])
        for name, r in results.items():
            t = statistics.median(r["times"])
            rows.append({
                "vehicle": vehicle, "map": map_, "distance_m": dist, "avg_speed_mps": speed, "n_steps": n,
                "problem": kind, "solver": name, "energy_kws": r["energy"] / 1e3,
                "gap_pct": 100.0 * (r["energy"] - best) / best, "violation": r["violation"],
                "iterations": r["iterations"], "status": r["status"], "median_time_s": t,
                "runs": len(r["times"]) if math.isfinite(t) else 0,
                "time_ratio_to_ours": t / t_ours if math.isfinite(t) else float("nan"),
            })
    return rows


def write_csv(path, rows):
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{r[k]:.7g}" if isinstance(r[k], float) else r[k]) for k in COLUMNS})


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--exe", required=True, help="the speed-advisor binary")
    ap.add_argument("--out", required=True, help="results directory (sweep.csv, summary.md)")
    ap.add_argument("--quick", action="store_true", help="a subset: maps type2 and loss-leaf, vehicle 1, 350 m and 2100 m")
    ap.add_argument("--runs", type=int, default=3, help="timed runs per solver (median reported)")
    ap.add_argument("--repeat-budget", type=float, default=1.0, help="stop repeating a solver after this many seconds")
    ap.add_argument("--slsqp-time-cap", type=float, default=5.0, help="SLSQP stops after this many seconds")
    ap.add_argument("--slsqp-max-iter", type=int, default=500)
    ap.add_argument("--no-slsqp", action="store_true")
    ap.add_argument("--dense-peers-max-steps", type=int, default=100,
                    help="run SLSQP and sqpmethod (dense QPs) only up to this N")
    args = ap.parse_args()

    maps, vehicles, segments = MAPS, VEHICLES, SEGMENTS
    if args.quick:
        maps, vehicles, segments = ["type2", "loss-leaf"], ["type1"], [(7.0, 350.0), (7.0, 2100.0)]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    problems = [(v, m, s, d, n) for n in STEPS for m in maps for v in vehicles for s, d in segments]
    t_start = time.perf_counter()
    for i, (v, m, s, d, n) in enumerate(problems, 1):
        t0 = time.perf_counter()
        rows += solve_problem(args, args.exe, v, m, s, d, n)
        ours = next(r for r in rows[::-1] if r["solver"] == "sqp-cold")
        write_csv(out / "sweep.csv", rows)
        print(f"[{i}/{len(problems)}] vehicle {v} map {m} {d:g} m @ {s:g} m/s N={n}: "
              f"ours {ours['energy_kws']:.2f} kWs gap {ours['gap_pct']:+.3f} % "
              f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    from report import summary  # noqa: E402  (same directory)

    text = summary(rows, time.perf_counter() - t_start)
    (out / "summary.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
