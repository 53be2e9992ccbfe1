"""Timing of the paper scenario against two baselines: ``python benchmarks/bench_simulate.py``.

Scenario (spec §8): BoundaryPDRBF (Table 1 gains, lambda = 200, the m l_xxxt(L) term included),
theta_d = 0.5 rad, disturbance "constant" (p1 = +0.5 N m, p2 = -0.5 N), 20 s at dt = 5e-4 s.

* flexmodal ``simulate`` (default method) on FD-100, FEM-20 and Galerkin-6 (if
  flexmodal.galerkin imports), each checked against its own dt/8 run (largest |theta| and |y(L)|
  difference).
* Baseline (a): a plain explicit leapfrog loop on the same FD-100 grid, with the model's sparse
  M^-1 K (in the coordinates (theta, l_1..l_N), where the FD mass matrix is diagonal) and the same
  law, rates by backward differences (spec §7). Its step is the closed loop's stability limit,
  found by bisection on the spectral radius of the linearized one-step map (weights frozen),
  times a safety factor, rounded so that it divides 5e-4. It runs a shorter span and is
  extrapolated linearly in the number of steps (said so in the output). The loop is checked
  against ``simulate(..., method="explicit")`` at the same step.
* Baseline (b): scipy ``solve_ivp`` on the same closed loop (``ClosedLoop.rhs``) with the
  Jacobian from ``ClosedLoop.jacobian`` (casadi): Radau over the full span, BDF over a short span
  extrapolated linearly.

Every time is a run's wall time (``time.perf_counter``) in this process after a warm-up run
(flexmodal: best of 2), including building the closed loop (casadi Jacobian, matrix exponentials).
``--profile`` adds a cProfile of the FD-100 flexmodal run. Single-threaded BLAS is forced (the
matrices are small; threads only contend).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import io  # noqa: E402
import math  # noqa: E402
import pstats  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402
from scipy.sparse import _sparsetools  # noqa: E402

import flexmodal as fm  # noqa: E402
from flexmodal.controllers import RBF_CENTRES, BoundaryPDRBF  # noqa: E402
from flexmodal.disturbances import as_disturbance  # noqa: E402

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


# ------------------------------------------------------------------------------------------------
# flexmodal
# ------------------------------------------------------------------------------------------------
def flexmodal_case(model, t_final, reference=True, repeat=2):
    run = lambda: fm.simulate(model, law(), t_final, dt=DT, theta_d=TH_D, disturbance=DIST)  # noqa: E731
    wall, r = min((timed(run) for _ in range(repeat)), key=lambda x: x[0])
    out = {"name": model.name, "wall": wall, "method": r.meta["method"], "result": r, "steps": len(r.t) - 1}
    if reference:
        wall8, r8 = timed(lambda: fm.simulate(model, law(), t_final, dt=DT / 8, theta_d=TH_D, disturbance=DIST))
        out.update(wall_ref=wall8, ref=r8, d_theta=float(np.abs(r["theta"] - r8["theta"][::8]).max()),
                   d_yL=float(np.abs(r["yL"] - r8["yL"][::8]).max()))
    return out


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
        return np.block([[2 * I - h * h * self.MiK.toarray() + h * h * Bm @ Gq, -I + h * h * Bm @ Gp],
                         [I, np.zeros((n, n))]])

    def stable_limit(self, lo=1e-8, hi=None):
        hi = hi or 2.0 / math.sqrt(np.abs(np.linalg.eigvals(self.MiK.toarray())).max())
        rho = lambda h: np.abs(np.linalg.eigvals(self.step_matrix(h))).max()  # noqa: E731
        assert rho(lo) <= 1 + 1e-9
        for _ in range(40):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if rho(mid) <= 1 + 1e-9 else (lo, mid)
        return lo, 2.0 / math.sqrt(np.abs(np.linalg.eigvals(self.MiK.toarray())).max())

    def run(self, h, n_steps, every, p1=0.5, p2=-0.5, thd=TH_D, kp=60.0, kd=30.0, k=20.0, lam=200.0,
            sig=0.01, b=0.5):
        """theta every ``every`` steps. The law as BoundaryPDRBF (consistent sign), weights by Euler."""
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
# baseline (b): scipy solve_ivp
# ------------------------------------------------------------------------------------------------
def ivp_case(model, span, method, rtol, atol):
    def build_and_run():
        cl = fm.ClosedLoop(model, law(), TH_D)
        d = as_disturbance(DIST)(0.0)  # constant
        z0 = cl.initial_state()
        tg = np.arange(int(round(span / DT)) + 1) * DT
        sol = solve_ivp(lambda t, z: cl.rhs(z, d), (0.0, span), z0, method=method,
                        jac=lambda t, z: cl.jacobian(z, d), rtol=rtol, atol=atol, t_eval=tg)
        if sol.status != 0:
            raise RuntimeError(sol.message)
        ys = {nm: cl.fo.C[cl.fo.index(nm)] @ sol.y[: cl.n] for nm in ("theta", "yL")}
        if cl.folded:  # the folded tip force w enters y(L)? only the shear row has feedthrough
            assert not np.any(cl.Dw[[cl.fo.index("theta"), cl.fo.index("yL")]])
        return ys, sol

    wall, (ys, sol) = timed(build_and_run)
    return wall, ys, sol


# ------------------------------------------------------------------------------------------------
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-final", type=float, default=20.0, help="scenario length [s] (default 20)")
    ap.add_argument("--explicit-span", type=float, default=0.5, help="span timed for the leapfrog loop [s]")
    ap.add_argument("--explicit-safety", type=float, default=0.95, help="leapfrog step / stability limit")
    ap.add_argument("--bdf-span", type=float, default=0.2, help="span timed for solve_ivp BDF [s]")
    ap.add_argument("--rtol", type=float, default=1e-3, help="solve_ivp rtol (atol = 1e-3 rtol)")
    ap.add_argument("--no-reference", action="store_true", help="skip the dt/8 reference runs")
    ap.add_argument("--profile", action="store_true", help="cProfile the FD-100 flexmodal run")
    args = ap.parse_args(argv)
    T = args.t_final
    ref = not args.no_reference
    print(f"scenario: BoundaryPDRBF, theta_d = {TH_D}, disturbance {DIST!r}, {T:g} s at dt = {DT:g} s")

    # --- flexmodal ------------------------------------------------------------------------------
    fd = fm.fd_model(P, 100)
    models = [fd, fm.fem_model(P, 20)]
    try:
        from flexmodal.reductions.modal import galerkin

        models.append(galerkin(P, 6))
    except ImportError as exc:  # pragma: no cover - while the reductions land
        print(f"(galerkin not available: {exc})")
    fm.simulate(fm.fd_model(P, 10), law(), 0.01, dt=1e-3)  # warm-up: imports, casadi, first calls
    cases = [flexmodal_case(m, T, ref) for m in models]
    for c in cases:
        c["theta_final"] = float(c["result"]["theta"][-1])
    print("\nflexmodal simulate, best of 2 runs each (closed-loop build included; dt/8 run for the error)")
    print(f"{'model':14s} {'method':8s} {'steps':>7s} {'wall [s]':>9s} {'us/step':>8s} {'max|dtheta| [rad]':>18s} "
          f"{'max|dy(L)| [m]':>15s} {'dt/8 wall [s]':>13s} {'theta(T)':>9s}")
    for c in cases:
        dth = f"{c['d_theta']:18.2e}" if ref else f"{'-':>18s}"
        dy = f"{c['d_yL']:15.2e}" if ref else f"{'-':>15s}"
        w8 = f"{c['wall_ref']:13.1f}" if ref else f"{'-':>13s}"
        print(f"{c['name']:14s} {c['method']:8s} {c['steps']:7d} {c['wall']:9.2f} {1e6 * c['wall'] / c['steps']:8.0f} "
              f"{dth} {dy} {w8} {c['theta_final']:9.5f}")
    fdc = cases[0]
    ref_theta = fdc["ref"]["theta"][::8] if ref else fdc["result"]["theta"]

    # --- (a) leapfrog -----------------------------------------------------------------------------
    lf = Leapfrog(fd)
    t_lim, (limit, open_limit) = timed(lf.stable_limit)
    every = int(math.ceil(DT / (args.explicit_safety * limit)))
    h = DT / every
    span = min(args.explicit_span, T)
    n_blocks = int(round(span / DT))
    n_steps = n_blocks * every
    # the loop is the library's leapfrog: check on a short span
    n_chk = 20 * every
    chk = fm.simulate(fd, law(), n_chk * h, dt=h, theta_d=TH_D, disturbance=DIST, method="explicit")
    d_chk = np.abs(lf.run(h, n_chk, every) - chk["theta"][::every]).max()
    wall_lf, th_lf = timed(lambda: lf.run(h, n_steps, every))
    full_steps = int(round(T / h))
    wall_lf_full = wall_lf * full_steps / n_steps
    err_lf = np.abs(th_lf - ref_theta[: n_blocks + 1]).max()
    print(f"\n(a) explicit leapfrog loop on {fd.name}: closed-loop stable step {limit:.4g} s "
          f"(open loop {open_limit:.4g} s; "
          f"bisection on the one-step map's spectral radius, {t_lim:.1f} s), run at dt = {h:.4g} s "
          f"({args.explicit_safety:g} x limit, 5e-4/{every})")
    print(f"    agrees with simulate(method='explicit') to {d_chk:.1e} rad over {n_chk} steps")
    print(f"    timed {span:g} s = {n_steps} steps: {wall_lf:.2f} s ({1e6 * wall_lf / n_steps:.1f} us/step); "
          f"EXTRAPOLATED linearly to {T:g} s ({full_steps} steps): {wall_lf_full:.0f} s")
    print(f"    max |theta - theta_ref| over the {span:g} s span: {err_lf:.2e} rad")

    # --- (b) solve_ivp ----------------------------------------------------------------------------
    rtol, atol = args.rtol, 1e-3 * args.rtol
    print(f"\n(b) scipy solve_ivp on the same closed loop, analytic (casadi) Jacobian, "
          f"rtol = {rtol:g}, atol = {atol:g}")
    radau = {}
    for c in cases:
        wall_r, ys_r, sol_r = ivp_case(models[cases.index(c)], T, "Radau", rtol, atol)
        if ref:
            e_th = np.abs(ys_r["theta"] - c["ref"]["theta"][::8]).max()
            e_y = np.abs(ys_r["yL"] - c["ref"]["yL"][::8]).max()
        else:
            e_th = np.abs(ys_r["theta"] - c["result"]["theta"]).max()
            e_y = np.abs(ys_r["yL"] - c["result"]["yL"]).max()
        radau[c["name"]] = (wall_r, e_th)
        print(f"    Radau on {c['name']:10s} full {T:g} s: {wall_r:6.2f} s (nfev {sol_r.nfev}, njev {sol_r.njev}, "
              f"nlu {sol_r.nlu}); max |theta - ref| {e_th:.2e} rad, max |y(L) - ref| {e_y:.2e} m; "
              f"flexmodal {c['wall']:.2f} s ({c['wall'] / wall_r:.1f}x the Radau time)")
    wall_r, err_r = radau[fd.name]
    bspan = min(args.bdf_span, T)
    wall_b, ys_b, sol_b = ivp_case(fd, bspan, "BDF", rtol, atol)
    th_b = ys_b["theta"]
    wall_b_full = wall_b * T / bspan
    err_b = np.abs(th_b - ref_theta[: len(th_b)]).max()
    print(f"    BDF, timed {bspan:g} s: {wall_b:.2f} s (nfev {sol_b.nfev}, nlu {sol_b.nlu}), EXTRAPOLATED linearly to "
          f"{T:g} s: {wall_b_full:.0f} s; max |theta - theta_ref| {err_b:.2e} rad over the span")

    # --- summary ----------------------------------------------------------------------------------
    w = fdc["wall"]
    print(f"\nsummary on {fd.name} ({T:g} s), flexmodal {w:.2f} s:")
    for label, other, target in (("(a) leapfrog loop [extrapolated]", wall_lf_full, 100),
                                 ("(b) solve_ivp Radau", wall_r, 10),
                                 ("(b) solve_ivp BDF [extrapolated]", wall_b_full, 10)):
        ratio = other / w
        verdict = "met" if ratio >= target else "NOT met"
        print(f"    {label:34s} {other:9.2f} s   flexmodal is {ratio:8.2f}x faster   target >= {target}x: {verdict}")
    acc = [("flexmodal", fdc.get("d_theta", float("nan"))), ("leapfrog", err_lf), ("Radau", err_r), ("BDF", err_b)]
    print("    accuracy (max |theta - dt/8 reference|, rad): " + ", ".join(f"{k} {v:.1e}" for k, v in acc)
          + "   (1e-4 required)")

    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        fm.simulate(fd, law(), T, dt=DT, theta_d=TH_D, disturbance=DIST)
        prof.disable()
        s = io.StringIO()
        pstats.Stats(prof, stream=s).sort_stats("tottime").print_stats(15)
        print(f"\ncProfile of flexmodal on {fd.name} ({T:g} s), top 15 by own time:")
        print(s.getvalue())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
