"""Work-precision of the paper scenario: ``python benchmarks/bench_simulate.py``.

Scenario (docs/simulation.md §6): BoundaryPDRBF (Table 1 gains, lambda = 200, the m l_xxxt(L)
term included), theta_d = 0.5 rad, disturbance "constant" (p1 = +0.5 N m, p2 = -0.5 N), 20 s,
output grid dt = 5e-4 s (40 001 points), on FD-100, FEM-20 and Galerkin-6.

For each model, one table: every method of ``flexmodal.simulate`` (``etdrk4`` at its default
and at other ``rtol``; the fixed-step methods at dt = 5e-4; ``exact`` is for linear laws only)
and scipy ``solve_ivp(method="Radau")`` on ``ClosedLoop.rhs`` with the casadi Jacobian
``ClosedLoop.jacobian`` at rtol 1e-3 ... 1e-6 (atol = 1e-3 rtol): wall time and the largest
error on the grid in theta, y(L) and the tip force F against a reference (``etdrk4`` at
rtol = 1e-10, checked against two independent integrators: Radau at rtol 1e-6 over the whole
run and the fixed-step ETD2 at dt/8 over the first second, printed).

The explicit leapfrog baseline runs at 0.95 x its closed-loop stability limit (bisection on the
spectral radius of its linearized one-step map, RBF weights frozen) over a short span and is
extrapolated linearly in the number of steps (said so). On FD-100 it is a hand-written numpy loop
over the sparse M^-1 K in (theta, l) coordinates (diagonal mass; checked against
``simulate(method="explicit")``), on the others ``simulate(method="explicit")`` itself.

Every time is a run's wall time (``time.perf_counter``) in this process after a warm-up,
including the closed-loop build (split, eigendecomposition, casadi Jacobian). The default method
and Radau at rtol 1e-4 (the ratio's pair) are each the best of 3 runs taken in turn, the FD
leapfrog loop the best of 2, the other rows one run. Single-threaded BLAS is forced. The ratios
printed at the end are the issue's targets: >= 10x faster than Radau(rtol = 1e-4), >= 1000x faster than the leapfrog.
``--quick`` runs 2 s instead of 20 s and skips the slow fixed-step methods. ``--adaptive-law``
prints only the AdaptiveBoundary table (fixed-step ``trbdf2`` against the adaptive ``trbdf2a``).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import cProfile
import io
import math
import pstats
import time

import numpy as np
import scipy.sparse as sp
from scipy.integrate import solve_ivp
from scipy.sparse import _sparsetools

import flexmodal as fm
from flexmodal.controllers import RBF_CENTRES, AdaptiveBoundary, BoundaryPD, BoundaryPDRBF
from flexmodal.disturbances import as_disturbance
from flexmodal.engine.integrate import explicit_step_limit

P = fm.PAPER
DT = 5e-4
TH_D = 0.5
DIST = "constant"


def law() -> BoundaryPDRBF:
    return BoundaryPDRBF()  # kp 60, kd 30, k 20, lambda 200, sigma 0.01, alpha 0, b 0.5


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


SIGNALS = ("theta", "yL", "F")


def errors(sig, ref):
    return [float(np.abs(np.asarray(sig[nm]) - ref[nm]).max()) for nm in SIGNALS]


def sim(model, t_final, **kw):
    return fm.simulate(model, law(), t_final, dt=DT, theta_d=TH_D, disturbance=DIST, **kw)


# ------------------------------------------------------------------------------------------------
# baseline (a): explicit leapfrog on FD-100
# ------------------------------------------------------------------------------------------------
class Leapfrog:
    """The FD model in (theta, l_1..l_N): diagonal mass, sparse M^-1 K, tip shear from 3 nodes."""

    def __init__(self, model):
        N = model.n_dof - 1
        self.N, n = N, N + 1
        x = np.arange(N + 1) * (P.L / N)
        # q = S^-1 (theta, l) with l_i = x_i theta + y_i
        Sinv = sp.lil_matrix((n, n))
        Sinv[0, 0] = 1.0
        for i in range(1, n):
            Sinv[i, i] = 1.0
            Sinv[i, 0] = -x[i]
        Sinv = Sinv.tocsr()
        Ml = (Sinv.T @ model.M @ Sinv).toarray()
        if np.abs(Ml - np.diag(np.diag(Ml))).max() > 1e-14 * np.abs(Ml).max():
            raise RuntimeError("the FD mass matrix is not diagonal in (theta, l)")
        Kl = sp.csr_matrix(Sinv.T @ model.K @ Sinv)
        Kl.eliminate_zeros()
        self.m_diag = np.diag(Ml)
        self.MiK = sp.csr_matrix(sp.diags(1.0 / self.m_diag) @ Kl)  # sparse M^-1 K
        Bl = Sinv.T @ model.B  # tau acts on theta, F on l_N
        assert np.flatnonzero(Bl[:, 0]).tolist() == [0] and np.flatnonzero(Bl[:, 1]).tolist() == [N]
        self.cs = model.outputs["lxxx_L"].cq @ Sinv  # tip shear row: -(l_N - 2 l_{N-1} + l_{N-2}) / dx^3
        assert np.flatnonzero(self.cs).tolist() == [N - 2, N - 1, N]

    def step_matrix(self, h, kp=60.0, kd=30.0, k=20.0):
        """One-step map of (q^n, q^{n-1}) for the linear part of the law (BoundaryPD, weights frozen)."""
        N, n = self.N, self.N + 1
        Gq, Gp = np.zeros((2, n)), np.zeros((2, n))
        Gq[0, 0], Gp[0, 0] = -kp - kd / h, kd / h  # tau = -kp theta - kd (theta^n - theta^{n-1}) / h
        Gq[1, N], Gp[1, N] = -k / h, k / h  # -k l_t(L)
        Gq[1] += k * self.cs + P.m * self.cs / h  # + k s + m (s^n - s^{n-1}) / h
        Gp[1] += -P.m * self.cs / h
        Bm = np.zeros((n, 2))
        Bm[0, 0], Bm[N, 1] = 1 / self.m_diag[0], 1 / self.m_diag[N]
        I = np.eye(n)
        return np.block(
            [[2 * I - h * h * self.MiK.toarray() + h * h * Bm @ Gq, -I + h * h * Bm @ Gp], [I, np.zeros((n, n))]]
        )

    def stable_limit(self, lo=1e-8, hi=None):
        hi = hi or 2.0 / math.sqrt(np.abs(np.linalg.eigvals(self.MiK.toarray())).max())
        rho = lambda h: np.abs(np.linalg.eigvals(self.step_matrix(h))).max()
        assert rho(lo) <= 1 + 1e-9
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if rho(mid) <= 1 + 1e-9 else (lo, mid)
        return lo, 2.0 / math.sqrt(np.abs(np.linalg.eigvals(self.MiK.toarray())).max())

    def run(self, h, n_steps, every, p1=0.5, p2=-0.5, thd=TH_D, kp=60.0, kd=30.0, k=20.0, lam=200.0, sig=0.01, b=0.5):
        """Theta every ``every`` steps. The law as BoundaryPDRBF (consistent sign), weights by Euler."""
        N, n = self.N, self.N + 1
        C = RBF_CENTRES
        cfix = (thd - C[2]) ** 2 + C[3] ** 2 + C[4] ** 2  # theta_d, 0, 0 inputs of the network
        c_e, c_et, inv2b2 = C[0], C[1], 1.0 / (2 * b * b)
        h2, hl, decay = h * h, h * lam, 1.0 - h * lam * sig
        i0, iN = 1.0 / self.m_diag[0], 1.0 / self.m_diag[N]
        Ap, Aj, Ax = self.MiK.indptr, self.MiK.indices, -h2 * self.MiK.data
        s2, s1, s0 = self.cs[N - 2], self.cs[N - 1], self.cs[N]
        m = P.m
        q, qp, qn, a = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        W, reg, phi = np.zeros((2, 5)), np.zeros(2), np.zeros(5)
        out = np.empty(n_steps // every + 1)
        out[0], j, s_prev = 0.0, 1, 0.0
        for it in range(n_steps):
            th = q[0]
            s = s2 * q[N - 2] + s1 * q[N - 1] + s0 * q[N]
            if it:
                tht, lNt, st = (th - qp[0]) / h, (q[N] - qp[N]) / h, (s - s_prev) / h
            else:
                tht = lNt = st = 0.0
            e, ua = th - thd, lNt - s
            np.exp(-((e - c_e) ** 2 + (tht - c_et) ** 2 + cfix) * inv2b2, out=phi)
            p_hat = W @ phi
            tau = -kp * e - kd * tht - p_hat[0]
            F = -k * ua + m * st - p_hat[1]
            reg[0], reg[1] = tht, ua
            W *= decay
            W += np.multiply.outer(hl * reg, phi)
            a.fill(0.0)
            _sparsetools.csr_matvec(n, n, Ap, Aj, Ax, q, a)  # a = -h^2 M^-1 K q
            a[0] += h2 * (tau + p1) * i0
            a[N] += h2 * (F + p2) * iN
            if it:
                np.subtract(2.0 * q, qp, out=qn)
                qn += a
            else:
                np.add(q, 0.5 * a, out=qn)
            qp, q, qn = q, qn, qp
            s_prev = s
            if (it + 1) % every == 0:
                out[j] = q[0]
                j += 1
        return out


# ------------------------------------------------------------------------------------------------
# baseline (b): scipy solve_ivp Radau
# ------------------------------------------------------------------------------------------------
def radau(model, span, rtol):
    """Signals theta, y(L), F on the output grid from Radau on ClosedLoop.rhs (closed loop built
    inside the timing).
    """
    cl = fm.ClosedLoop(model, law(), TH_D)
    d = as_disturbance(DIST)(0.0)  # constant
    tg = np.arange(round(span / DT) + 1) * DT
    sol = solve_ivp(
        lambda t, z: cl.rhs(z, d),
        (0.0, span),
        cl.initial_state(),
        method="Radau",
        jac=lambda t, z: cl.jacobian(z, d),
        rtol=rtol,
        atol=1e-3 * rtol,
        t_eval=tg,
    )
    if sol.status != 0:
        raise RuntimeError(sol.message)
    _, sig = cl.evaluate(sol.y, np.repeat(d[:, None], len(tg), axis=1))
    return {nm: sig[nm] for nm in SIGNALS}, sol


def explicit_limit(model, safety=1e-9):
    """Closed-loop stability limit of simulate(method="explicit") (leapfrog on q, backward-difference
    rates, Euler on the other states), law linearized with the weights frozen (BoundaryPD gains).
    """
    cl = fm.ClosedLoop(model, BoundaryPD(), TH_D)
    J, n, nz = cl.jacobian(cl.equilibrium()), model.n_dof, cl.n_z

    def rho(h):  # map of (z^n, q^{n-1})
        M = np.zeros((nz + n, nz + n))
        a = J[n : 2 * n]  # accelerations
        M[:n, :n] += 2 * np.eye(n)
        M[:n, nz:] -= np.eye(n)
        M[:n, :nz] += h * h * a
        M[n : 2 * n] = (M[:n] - np.hstack([np.eye(n), np.zeros((n, nz))])) / h
        M[2 * n : nz, :nz] = np.eye(nz)[2 * n :] + h * J[2 * n :]
        M[nz:, :n] = np.eye(n)
        return np.abs(np.linalg.eigvals(M)).max()

    lo, hi = 1e-9, explicit_step_limit(cl)
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if rho(mid) <= 1 + safety else (lo, mid)
    return lo


# ------------------------------------------------------------------------------------------------
def model_table(model, T, quick, rtols, leap=None):
    """Work-precision rows for one model; returns (rows, default wall, radau1e-4 wall, leapfrog wall)."""
    name = model.name
    _, ref_r = timed(lambda: sim(model, T, rtol=1e-10))
    ref = {nm: ref_r[nm] for nm in SIGNALS}
    rows = []
    # the default and the Radau run it is compared with, timed in turn three times (the machine's
    # speed drifts over a run of this script): each the best of its three
    walls, radau4 = [], []
    for _ in range(3):
        walls.append(timed(lambda: sim(model, T)))
        radau4.append(timed(lambda: radau(model, T, 1e-4)))
    wall, r = min(walls, key=lambda x: x[0])
    rows.append(
        (
            f"simulate auto -> {r.meta['method']} (rtol {r.meta.get('rtol', '-')}, {r.meta.get('steps', '-')} steps)",
            wall,
            *errors(r, ref),
        )
    )
    for rt in rtols:
        w, rr = timed(lambda rt=rt: sim(model, T, method="etdrk4", rtol=rt))
        rows.append((f"simulate etdrk4 rtol {rt:g} ({rr.meta['steps']} steps)", w, *errors(rr, ref)))
    methods = ("etd2",) if quick else ("etd2", "trbdf2", "trapezoidal")
    for mth in methods:
        try:
            w, rr = timed(lambda mth=mth: sim(model, T, method=mth))
            rows.append((f"simulate {mth} (dt = 5e-4)", w, *errors(rr, ref)))
        except Exception as exc:  # e.g. etd2's folded split is not accurate: reported, not hidden
            rows.append((f"simulate {mth}: {type(exc).__name__}: {exc}"[:90], float("nan"), *([float("nan")] * 3)))
    rows.append(
        ("simulate exact: linear laws only (ValueError for BoundaryPDRBF)", float("nan"), *([float("nan")] * 3))
    )
    radau_walls = {}
    for rt in (1e-3, 1e-4, 1e-5, 1e-6):
        w, (sig, sol) = min(radau4, key=lambda x: x[0]) if rt == 1e-4 else timed(lambda rt=rt: radau(model, T, rt))
        radau_walls[rt] = w
        rows.append((f"scipy Radau rtol {rt:g} (nfev {sol.nfev}, nlu {sol.nlu})", w, *errors(sig, ref)))
        if rt == 1e-6:
            radau6 = sig
    # the reference against independent integrators
    chk = errors(radau6, ref)
    span = min(1.0, T)
    e2 = fm.simulate(model, law(), span, dt=DT / 8, theta_d=TH_D, disturbance=DIST, method="etd2")
    n1 = round(span / DT) + 1
    chk2 = [float(np.abs(e2[nm][::8] - ref[nm][:n1]).max()) for nm in SIGNALS]
    # explicit leapfrog at its closed-loop limit, extrapolated
    what = "extrapolated"
    if leap is not None:
        leap_wall = leap
    else:
        h_lim = explicit_limit(model)
        every = math.ceil(DT / (0.95 * h_lim))
        h = DT / every
        # at least 0.05 s and 40 000 steps (or the whole run): the fixed cost of a run (the closed
        # loop, the compiled right-hand side) must not be extrapolated with the steps
        n_all = round(T / h)
        n_e = min(n_all, max(round(0.05 / h), 40_000))
        w_e, _ = timed(
            lambda: fm.simulate(model, law(), n_e * h, dt=h, theta_d=TH_D, disturbance=DIST, method="explicit")
        )
        leap_wall = w_e * n_all / n_e
        what = "the whole run" if n_e == n_all else "extrapolated"
        print(
            f"    {name}: simulate(method='explicit') closed-loop limit {h_lim:.4g} s, run at {h:.4g} s; "
            f"timed {n_e} steps: {w_e:.2f} s, {what}: {leap_wall:.0f} s"
        )
    rows.append((f"explicit leapfrog at 0.95 x its limit [{what}]", leap_wall, *([float("nan")] * 3)))
    print(
        f"\n{name}, {T:g} s, reference etdrk4 rtol 1e-10 ({ref_r.meta['steps']} steps); reference vs "
        f"Radau rtol 1e-6: theta {chk[0]:.1e}, y(L) {chk[1]:.1e}, F {chk[2]:.1e}; vs ETD2 at dt/8 over "
        f"{span:g} s: {chk2[0]:.1e}, {chk2[1]:.1e}, {chk2[2]:.1e}; max|F_ref| = {np.abs(ref['F']).max():.3f} N"
    )
    print("| method | wall [s] | err θ [rad] | err y(L) [m] | err F [N] |\n|---|---|---|---|---|")
    for lab, w, *e in rows:
        es = " | ".join("–" if not math.isfinite(x) else f"{x:.1e}" for x in e)
        print(f"| {lab} | {'–' if not math.isfinite(w) else f'{w:.3g}'} | {es} |")
    return rows, wall, radau_walls[1e-4], leap_wall, ref, r


def fd_leapfrog(fd, T, args, ref_theta):
    lf = Leapfrog(fd)
    t_lim, (limit, open_limit) = timed(lf.stable_limit)
    every = math.ceil(DT / (args.explicit_safety * limit))
    h = DT / every
    span = min(args.explicit_span, T)
    n_blocks = round(span / DT)
    n_steps = n_blocks * every
    n_chk = 20 * every
    chk = fm.simulate(fd, law(), n_chk * h, dt=h, theta_d=TH_D, disturbance=DIST, method="explicit")
    d_chk = np.abs(lf.run(h, n_chk, every) - chk["theta"][::every]).max()
    wall_lf, th_lf = min((timed(lambda: lf.run(h, n_steps, every)) for _ in range(2)), key=lambda x: x[0])
    full_steps = round(T / h)
    wall_full = wall_lf * full_steps / n_steps
    err_lf = np.abs(th_lf - ref_theta[: n_blocks + 1]).max()
    print(
        f"    {fd.name}: leapfrog loop, closed-loop stable step {limit:.4g} s (open loop {open_limit:.4g} s; "
        f"bisection {t_lim:.1f} s), run at {h:.4g} s (5e-4/{every}); agrees with simulate(method='explicit') "
        f"to {d_chk:.1e} rad over {n_chk} steps; timed {span:g} s = {n_steps} steps: {wall_lf:.2f} s "
        f"({1e6 * wall_lf / n_steps:.1f} us/step), EXTRAPOLATED to {T:g} s: {wall_full:.0f} s; "
        f"max|theta - ref| over the span {err_lf:.1e} rad"
    )
    return wall_full


def adaptive_law_table(T, spec="fd:100/node"):
    """AdaptiveBoundary (the adaptive payload estimate, its m_hat l_xxxt(L) stiff): the fixed-step
    TR-BDF2 at dt = 5e-4 against the adaptive ``trbdf2a`` (default and other rtol), errors in theta,
    y(L), F against two references: ``trbdf2a`` at rtol = 1e-8 over the whole run and the
    fixed-step TR-BDF2 at dt/8 over the first 2 s (a different projection discretization).
    """
    model = fm.build_model(spec, P)
    ab = AdaptiveBoundary()
    run = lambda **kw: fm.simulate(model, ab, T, dt=DT, theta_d=TH_D, disturbance=DIST, **kw)
    ref = run(method="trbdf2a", rtol=1e-8)
    t8 = min(T, 2.0)
    r8 = fm.simulate(model, ab, t8, dt=DT / 8, theta_d=TH_D, disturbance=DIST, method="trbdf2")
    n8 = round(t8 / DT) + 1
    ref8 = {nm: r8[nm][::8] for nm in ("theta", "yL", "F")}
    print(
        f"\nAdaptiveBoundary on {model.name}, {T:g} s (max |F_ref| = {np.abs(ref['F']).max():.3f} N); errors: "
        f"vs trbdf2a rtol 1e-8 (whole run) | vs trbdf2 dt/8 (first {t8:g} s)"
    )
    print(
        f"    references differ by theta {np.abs(ref['theta'][:n8] - ref8['theta']).max():.1e}, "
        f"y(L) {np.abs(ref['yL'][:n8] - ref8['yL']).max():.1e}, F {np.abs(ref['F'][:n8] - ref8['F']).max():.1e}"
    )
    rows = [("trbdf2 (dt = 5e-4)", dict(method="trbdf2"))]
    rows += [
        (f"trbdf2a rtol {rt:g}{' (default)' if rt == 5e-7 else ''}", dict(method="trbdf2a", rtol=rt))
        for rt in (1e-5, 1e-6, 5e-7, 3e-7)
    ]
    print(
        f"    {'method':32s} {'time [s]':>9s} {'steps':>6s}  {'theta':>8s} {'y(L)':>8s} {'F':>8s} | "
        f"{'theta':>8s} {'y(L)':>8s} {'F':>8s}"
    )
    for name, kw in rows:
        w, r = timed(lambda kw=kw: run(**kw))
        e1 = [np.abs(r[nm] - ref[nm]).max() for nm in ("theta", "yL", "F")]
        e2 = [np.abs(r[nm][:n8] - ref8[nm]).max() for nm in ("theta", "yL", "F")]
        print(
            f"    {name:32s} {w:9.2f} {r.meta.get('steps', len(r.t) - 1):6d}  "
            + " ".join(f"{e:8.1e}" for e in e1)
            + " | "
            + " ".join(f"{e:8.1e}" for e in e2)
        )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-final", type=float, default=20.0, help="scenario length [s] (default 20)")
    ap.add_argument("--explicit-span", type=float, default=0.2, help="span timed for the FD leapfrog loop [s]")
    ap.add_argument("--explicit-safety", type=float, default=0.95, help="leapfrog step / stability limit")
    ap.add_argument("--models", default="fd:100/node,fem:20,galerkin:6")
    ap.add_argument("--quick", action="store_true", help="2 s, fewer methods")
    ap.add_argument("--profile", action="store_true", help="cProfile the FD-100 default run")
    ap.add_argument(
        "--adaptive-law", action="store_true", help="only the AdaptiveBoundary table (trbdf2 against trbdf2a on FD-100)"
    )
    args = ap.parse_args(argv)
    if args.adaptive_law:
        fm.simulate(fm.fd_model(P, 10, tip_shear="node"), AdaptiveBoundary(), 0.01, dt=1e-3)  # warm-up
        adaptive_law_table(2.0 if args.quick else args.t_final)
        return 0
    T = 2.0 if args.quick else args.t_final
    print(
        f"scenario: BoundaryPDRBF, theta_d = {TH_D}, disturbance {DIST!r}, {T:g} s, output grid dt = {DT:g} s; "
        f"{os.cpu_count()} CPUs, single-threaded BLAS"
    )
    fm.simulate(fm.fd_model(P, 10, tip_shear="node"), law(), 0.01, dt=1e-3)  # warm-up: imports, casadi, first calls
    fm.simulate(fm.fd_model(P, 10, tip_shear="node"), law(), 0.01, dt=1e-3, method="trbdf2")
    summary = []
    for spec in args.models.split(","):
        model = fm.build_model(spec, P)
        leap = None
        if spec.startswith("fd:"):
            ref_theta = sim(model, min(T, args.explicit_span) + DT, rtol=1e-10)["theta"]
            leap = fd_leapfrog(model, T, args, ref_theta)
        _rows, w, w_r4, w_lf, _ref, r = model_table(model, T, args.quick, (1e-5, 1e-6, 1e-8), leap)
        summary.append((model.name, w, w_r4, w_lf, r))
    print(
        "\nratios (the issue's targets: >= 10x faster than Radau(rtol = 1e-4) at no worse error in theta and "
        "y(L), F within 1e-3 max|F|; >= 1000x faster than the leapfrog)"
    )
    for name, w, w_r4, w_lf, r in summary:
        print(
            f"    {name:12s} simulate {w:.3f} s ({r.meta['method']}): Radau 1e-4 {w_r4:.2f} s -> {w_r4 / w:.1f}x "
            f"[{'met' if w_r4 / w >= 10 else 'NOT met'}]; leapfrog {w_lf:.0f} s -> {w_lf / w:.0f}x "
            f"[{'met' if w_lf / w >= 1000 else 'NOT met'}]"
        )
    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        sim(fm.fd_model(P, 100, tip_shear="node"), T)
        prof.disable()
        s = io.StringIO()
        pstats.Stats(prof, stream=s).sort_stats("tottime").print_stats(15)
        print(s.getvalue())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
