#!/usr/bin/env python3
"""Side-by-side solvers on exported whole-body QPs (issue 10; format: docs/QP-EXPORT.md).

    .venv/bin/python tools/qp-compare/compare.py EXPORT.jsonl [--bench target/release/artemis-qp-bench]
        [--wbc config/wbc.toml] [--clarabel LABEL:SPEC ...] [--limit N] [--no-time-limit]

Reads every record of an `artemis-controller --export-qp` file, in order, and solves it with

* OSQP with the settings of Table 4.4 of the dissertation (Section 4.2, "OSQP settings for
  Whole-Body Control"): warm start on, adaptive rho interval 50, scaling 100, scaled termination
  on, time limit 1e-3 s, relative and absolute tolerance 1e-5, at most 1000 iterations, check
  termination every iteration. As the dissertation used it for walking, one OSQP solver is set
  up on the first QP and then only updated (values of P, A, q, l, u; the pattern is fixed), and
  it warm starts from the previous solution.
* ProxQP (proxsuite, dense backend: all n variables) with its default tolerance (eps_abs 1e-5,
  eps_rel 0), set up once and then updated, warm started from the previous result. The
  dissertation names ProxQP as its running solver without settings.
* clarabel, the Rust one (`artemis-qp-bench --json`, run from here): the settings of `--wbc`
  (`config/wbc.toml` [solver]) and one solver whose values are updated, exactly as the
  controller runs it; `--clarabel LABEL:SPEC` adds rows with other settings.

It reports, per solver: solve time (median / p99 / max), iterations, status counts, the
deviation of q̈, forces and τ from the controller's clarabel solution stored in each record
(p99 / max over the QPs), the dynamics residual max |A_eq x − b_eq| and the bound violation
max(A_in x − b_in, 0) (friction pyramid, normal force, torque limits). Deviations and
residuals are over every QP that returned a finite x, including OSQP's time-limited ones
(the controller would use those).

Times: "update + solve" is what one QP costs a controller that keeps the solver: for OSQP
`update_time + solve_time + polish_time` from its info (its update refactors the KKT matrix),
for ProxQP the update's `setup_time` plus `solve_time`, for clarabel the `Instant` around
`solve()` (its value update only copies and rescales). All are the solvers' own clocks,
without Python overhead.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
import scipy.sparse as sp


def records(path, limit=None):
    with open(path) as f:
        for i, line in enumerate(f):
            if limit is not None and i >= limit:
                return
            if line.strip():
                yield json.loads(line)


def csc(m, rows, cols):
    return sp.csc_matrix(
        (np.array(m["nzval"], dtype=float), np.array(m["rowval"]), np.array(m["colptr"])),
        shape=(rows, cols),
    )


class Problem:
    """One record as numpy/scipy data."""

    def __init__(self, r):
        self.n, self.m, self.zero = r["n"], r["m"], r["zero"]
        self.P = csc(r["P"], self.n, self.n)  # upper triangle, explicit zeros kept
        self.A = csc(r["A"], self.m, self.n)
        self.q = np.array(r["q"])
        self.b = np.array(r["b"])
        self.l = np.concatenate([self.b[: self.zero], np.full(self.m - self.zero, -np.inf)])
        self.blocks = r["blocks"]
        self.x_ref = None if r["x"] is None else np.array(r["x"])
        self.seq = r["seq"]

    def full_p(self):
        d = self.P.toarray()
        return d + d.T - np.diag(np.diag(d))

    def metrics(self, x):
        res = self.A @ x - self.b
        out = {
            "eq": float(np.max(np.abs(res[: self.zero]))),
            "viol": float(max(0.0, np.max(res[self.zero :]))),
        }
        if self.x_ref is not None:
            for k, (s, e) in self.blocks.items():
                out[k] = float(np.max(np.abs(x[s:e] - self.x_ref[s:e])))
        return out


# Table 4.4 of the dissertation.
TABLE_4_4 = {
    "warm_starting": True,
    "adaptive_rho_interval": 50,
    "scaling": 100,
    "scaled_termination": True,
    "time_limit": 1e-3,
    "eps_rel": 1e-5,
    "eps_abs": 1e-5,
    "max_iter": 1000,
    "check_termination": 1,
}


class Osqp:
    name = "OSQP (Table 4.4)"

    def __init__(self, time_limit=True):
        import osqp

        self.osqp = osqp
        self.solver = None
        self.settings = dict(TABLE_4_4)
        if not time_limit:
            self.settings["time_limit"] = 1e10  # OSQP 1.x default: none
            self.name = "OSQP (Table 4.4, no time limit)"

    def solve(self, p):
        first = self.solver is None
        if first:
            self.solver = self.osqp.OSQP()
            self.solver.setup(P=p.P, q=p.q, A=p.A, l=p.l, u=p.b, verbose=False, **self.settings)
        else:
            self.solver.update(Px=p.P.data, Ax=p.A.data, q=p.q, l=p.l, u=p.b)
        res = self.solver.solve()
        info = res.info
        update_time = 0.0 if first else info.update_time
        t = update_time + info.solve_time + info.polish_time
        x = None if res.x is None or not np.all(np.isfinite(res.x)) else np.array(res.x)
        return t, int(info.iter), str(info.status), x


class ProxQp:
    name = "ProxQP (dense, defaults)"

    def __init__(self):
        import proxsuite

        self.px = proxsuite.proxqp
        self.qp = None

    def solve(self, p):
        H = p.full_p()
        A = p.A.toarray()
        ae, be = A[: p.zero], p.b[: p.zero]
        C, u = A[p.zero :], p.b[p.zero :]
        lo = np.full(len(u), -1e20)
        if self.qp is None:
            self.qp = self.px.dense.QP(p.n, p.zero, p.m - p.zero)
            self.qp.settings.initial_guess = self.px.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
            self.qp.settings.verbose = False
            self.qp.settings.compute_timings = True
            self.qp.init(H, p.q, ae, be, C, lo, u)
        else:
            self.qp.update(H, p.q, ae, be, C, lo, u)
        self.qp.solve()
        info = self.qp.results.info
        t = (info.setup_time + info.solve_time) * 1e-6
        x = np.array(self.qp.results.x)
        if not np.all(np.isfinite(x)):
            x = None
        return t, int(info.iter), str(info.status).split(".")[-1], x


def rust_clarabel(args, spec):
    fd, path = tempfile.mkstemp(suffix=".json")
    os.close(fd)
    cmd = [args.bench, args.export, "--json", path, "--wbc", args.wbc]
    if spec:
        cmd += ["--set", spec]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
    with open(path) as f:
        data = json.load(f)
    os.unlink(path)
    return {s["seq"]: s for s in data["solves"]}


def q(v, p):
    return float(np.quantile(np.array(v), p)) if v else float("nan")


def summarise(name, rows):
    t = [r["t"] for r in rows]
    it = [r["iter"] for r in rows]
    status = {}
    for r in rows:
        status[r["status"]] = status.get(r["status"], 0) + 1
    m = [r["m"] for r in rows if r["m"] is not None]

    def dev(k):
        v = [x[k] for x in m if k in x]
        return f"{q(v, 0.99):.1e} / {max(v):.1e}" if v else "-"

    eq = max((x["eq"] for x in m), default=float("nan"))
    viol = max((x["viol"] for x in m), default=float("nan"))
    st = ", ".join(f"{k} {v}" for k, v in sorted(status.items()))
    return (
        f"| {name} | {len(rows)} | {q(t, 0.5) * 1e6:.0f} | {q(t, 0.99) * 1e6:.0f} | {max(t) * 1e6:.0f} "
        f"| {q(it, 0.5):.0f} / {max(it)} | {st} | {dev('qdd')} | {dev('f')} | {dev('tau')} "
        f"| {eq:.1e} | {viol:.1e} |"
    )


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("export")
    ap.add_argument("--bench", default="target/release/artemis-qp-bench")
    ap.add_argument("--wbc", default="config/wbc.toml", help="the [solver] settings for clarabel")
    ap.add_argument(
        "--clarabel",
        action="append",
        metavar="LABEL:SPEC",
        help="an extra clarabel row: artemis-qp-bench --set SPEC on top of --wbc (repeatable)",
    )
    ap.add_argument("--limit", type=int, help="only the first N records")
    ap.add_argument("--no-time-limit", action="store_true", help="also OSQP without the time limit")
    args = ap.parse_args()

    solvers = [Osqp()]
    if args.no_time_limit:
        solvers.append(Osqp(time_limit=False))
    solvers.append(ProxQp())
    rows = {s.name: [] for s in solvers}
    rust = {"clarabel (Rust, wbc.toml)": rust_clarabel(args, "")}
    for item in args.clarabel or []:
        label, spec = item.rsplit(":", 1)
        rust[label] = rust_clarabel(args, spec)
    for label in rust:
        rows[label] = []
    for rec in records(args.export, args.limit):
        p = Problem(rec)
        for s in solvers:
            t, it, status, x = s.solve(p)
            rows[s.name].append(
                {"t": t, "iter": it, "status": status, "m": None if x is None else p.metrics(x)}
            )
        for label, res in rust.items():
            r = res.get(p.seq)
            if r is None:
                continue
            x = None if r["x"] is None else np.array(r["x"])
            rows[label].append(
                {
                    "t": r["time"],
                    "iter": r["iterations"],
                    "status": r["status"],
                    "m": None if x is None else p.metrics(x),
                }
            )
    print(
        "| solver | QPs | median µs | p99 µs | max µs | iterations median / max | status "
        "| Δq̈ p99 / max | Δf N p99 / max | Δτ N·m p99 / max | dynamics residual max "
        "| bound violation max |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for name, r in rows.items():
        if r:
            print(summarise(name, r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
