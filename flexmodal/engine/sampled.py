r"""The loop as it is built, in simulation: the law at the sample instants, its outputs delayed and
held, through the actuator's limits, on quantized and noisy measurements (docs/simulation.md §7).

The plant :math:`\dot x = Ax + B_c u + B_p p` is linear, so between two events (a sample, an input
switch :math:`kT + h`, an output time) it is propagated exactly with the input held (ZOH) or
ramped (FOH): :math:`x(t + \Delta) = e^{A\Delta}x + \Psi_1(\Delta)v_0 + \Psi_2(\Delta)v_1` for
:math:`v(s) = v_0 + s v_1`, the :math:`\Psi` from one exponential of an augmented matrix per
distinct Δ (cached). The disturbance p is held at each segment's midpoint (exact for constant
disturbances; second order in the segment length otherwise).

At a sample :math:`t_k = kT` the law reads :math:`y_k = Cx(t_k) + D_c u(t_k^-) + D_p p(t_k)`: the
input applied just before the sample (causal; a force-balance tip shear reads the held force, so
there is no algebraic loop), plus noise, then quantized. Rates are the model's own rows
(``rate_estimate="exact"``) or filtered backward differences of the sampled base signals. The
law's output :math:`u_k` passes dead zone, rate limit and saturation and is applied from
:math:`t_k + h`. The law's own states (RBF weights, the adaptive m̂) are updated once per sample,
:math:`\xi_{k+1} = \xi_k + T\dot\xi(t_k)` (projected on their bounds): the discrete update a
controller on a rig runs, which is what the loop models.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla

from flexmodal.controllers.base import references
from flexmodal.engine.integrate import SimulationDiverged, on_grid
from flexmodal.loop import RATES

__all__ = ["run_sampled"]

_TAU, _F, _P1, _P2 = 0, 1, 2, 3
#: a state beyond this modulus (times the run's scale) is a divergence
DIVERGED = 1e9


class _Propagator:
    """x(t + Δ) = Φx + Ψ1 v0 + Ψ2 v1 for the input v(s) = v0 + s v1, one expm per distinct Δ."""

    def __init__(self, A, ramps: bool, unit: float):
        self.A, self.ramps, self.unit = A, ramps, unit
        self.cache: dict = {}

    def __call__(self, delta: float):
        key = round(delta / self.unit * 1e9)
        got = self.cache.get(key)
        if got is None:
            n = self.A.shape[0]
            m = 3 if self.ramps else 2
            M = np.zeros((m * n, m * n))
            M[:n, :n] = self.A
            M[:n, n : 2 * n] = np.eye(n)
            if self.ramps:
                M[n : 2 * n, 2 * n :] = np.eye(n)
            E = sla.expm(M * delta)
            got = (E[:n, :n], E[:n, n : 2 * n], E[:n, 2 * n :] if self.ramps else None)
            self.cache[key] = got
        return got


def _n_samples(t_end: float, T: float) -> int:
    """The samples 0, T, ..., (K-1)T of a run to t_end: K."""
    return math.floor(t_end / T * (1 + 1e-12)) + 1


def _offsets(t: np.ndarray, T: float):
    """For each output time: the last sample k at or before it, the offset t - kT, and that offset
    as an integer key (in units of 1e-9 T: the offsets of commensurate grids coincide).
    """
    k = np.minimum(np.floor(t / T * (1 + 1e-12) + 1e-9).astype(int), _n_samples(float(t[-1]), T) - 1)
    off = t - k * T
    return k, off, np.round(off / T * 1e9).astype(np.int64)


def _events(t_end: float, T: float, h: float, t_out: np.ndarray):
    """Sorted event times with flags (sample k or -1, apply k or -1, output j or -1)."""
    n_s = _n_samples(t_end, T)
    ks = np.arange(n_s)
    ts = ks * T
    ta = ts + h
    keep = ta <= t_end * (1 + 1e-12)
    tol = 1e-9 * T
    times = np.concatenate([ts, ta[keep], t_out])
    kind = np.concatenate([np.zeros(n_s), np.ones(int(keep.sum())), np.full(t_out.size, 2)]).astype(int)
    idx = np.concatenate([ks, ks[keep], np.arange(t_out.size)])
    order = np.lexsort((kind, times))
    times, kind, idx = times[order], kind[order], idx[order]
    # merge times within tol: one event time, several flags
    out: list[list] = []
    for tt, kk, ii in zip(times, kind, idx, strict=True):
        if out and tt - out[-1][0] <= tol:
            out[-1][1 + kk] = ii
        else:
            ev = [tt, -1, -1, -1]
            ev[1 + kk] = ii
            out.append(ev)
    return out


class _Sampler:
    """What happens at a sample: the measurement (noise, quantization, rate estimates), the law,
    its state update and the actuator chain (module docstring).
    """

    def __init__(self, cl, loop, T, z0):
        fo, ctrl, p = cl.fo, cl.controller, cl.p
        names = tuple(fo.output_names)
        lim = loop.limits
        mode, self.tau_f = lim["rate_estimate"]
        self.reads = reads = sorted(set(ctrl.reads(p)) | set(ctrl.nl_reads()))
        self.derived = derived = {r: RATES[r] for r in reads if r in RATES and mode == "difference"}
        for r in reads:
            base = derived.get(r, r)
            if base not in names:
                hint = (
                    "; its tip shear is the payload's force balance (an input feedthrough): a sampled law "
                    "cannot read that rate exactly; use Loop(rate_estimate='difference') or a model that "
                    "measures it (fd:N/node, fem:N/element, amm:n, galerkin:n)"
                    if r == "lxxx_L_t"
                    else ""
                )
                raise ValueError(f"the law reads {r!r}, which model {fo.name!r} does not measure{hint}")
        for nm in list(lim["quantization"]) + list(lim["noise"]):
            if nm not in names:
                raise ValueError(f"Loop: model {fo.name!r} has no measurement {nm!r} to quantize or add noise to")
        self.sensed = sensed = sorted({derived.get(r, r) for r in reads} | set(lim["quantization"]) | set(lim["noise"]))
        rows = [names.index(s) for s in sensed]
        self.G = np.zeros((2, len(reads)))
        for (inp, sig), g in ctrl.gains(p).items():
            self.G[("tau", "F").index(inp), reads.index(sig)] += g
        D = fo.D
        self.Cs, self.Dc, self.Dp = fo.C[rows], D[rows][:, [_TAU, _F]], D[rows][:, [_P1, _P2]]
        self.cl, self.ctrl, self.p, self.T, self.lim = cl, ctrl, p, T, lim
        self.xi = np.array(z0[cl.i_xi :], dtype=float)
        self.bounds = ctrl.state_bounds(p)
        self.rng = np.random.default_rng(loop.seed)
        self.colored = {nm: 0.0 for nm, (_, bw) in lim["noise"].items() if bw is not None}
        self.prev_base: dict = {}
        self.rate_est: dict = {}
        self.u_last = np.zeros(2)
        self.cmd_raw = np.zeros(2)
        self.meas_names = sensed + [r for r in derived if r not in sensed]
        self.ys: dict = dict.fromkeys(self.meas_names, 0.0)
        self.n_samples = 0

    def __call__(self, te, x, u_before, d_now):
        """The command u_k at the sample time te, from the plant state x and the input applied just before."""
        T, lim, ctrl, p, cl = self.T, self.lim, self.ctrl, self.p, self.cl
        y = self.Cs @ x + self.Dc @ u_before + self.Dp @ d_now
        ys = dict(zip(self.sensed, y, strict=True))
        for nm, (std, bw) in lim["noise"].items():
            if bw is None:
                ys[nm] = ys[nm] + std * self.rng.standard_normal()
            else:
                a = math.exp(-bw * T)
                self.colored[nm] = a * self.colored[nm] + std * math.sqrt(1 - a * a) * self.rng.standard_normal()
                ys[nm] = ys[nm] + self.colored[nm]
        for nm, q in lim["quantization"].items():
            ys[nm] = q * round(ys[nm] / q)
        for r, base in self.derived.items():
            b = ys[base]
            r_prev = self.rate_est.get(r, 0.0)
            prev = self.prev_base.get(base)
            self.rate_est[r] = 0.0 if prev is None else (self.tau_f * r_prev + b - prev) / (self.tau_f + T)
            self.prev_base[base] = b
            ys[r] = self.rate_est[r]
        th, th_t, th_tt = (float(v) for v in cl.reference(te))
        refs = references(p, th, th_t)
        reads = self.reads
        u_cmd = self.G @ (np.array([ys[r] for r in reads]) - np.array([refs.get(r, 0.0) for r in reads]))
        sig = dict(ys)
        if cl.moving:
            sig.update(theta_d_t=th_t, theta_d_tt=th_tt)
        xi = self.xi
        tau_nl, F_nl, c_nl = ctrl.nl_output(list(xi), sig, th, p)
        u_cmd = u_cmd + np.array([float(tau_nl), float(F_nl)])
        if ctrl.nonlinear_tip_rate:
            u_cmd[1] += float(c_nl) * ys["lxxx_L_t"]
        if xi.size:
            xi = xi + T * np.asarray(ctrl.nl_state_derivative(list(xi), sig, th, p), dtype=float).ravel()
            self.xi = xi if self.bounds is None else np.clip(xi, self.bounds[0], self.bounds[1])
        self.cmd_raw, self.ys = u_cmd, ys
        u = u_cmd.copy()
        sat, rl, dz = lim["saturation"], lim["rate_limit"], lim["dead_zone"]
        for j, nm in enumerate(("tau", "F")):
            if nm in dz:
                u[j] = u[j] - math.copysign(min(abs(u[j]), dz[nm]), u[j])
            if nm in rl:
                u[j] = self.u_last[j] + min(max(u[j] - self.u_last[j], -rl[nm] * T), rl[nm] * T)
            if nm in sat:
                u[j] = min(max(u[j], -sat[nm]), sat[nm])
        self.u_last = u
        self.n_samples += 1
        return u

    def held(self):
        """(what the law read, its command before the actuator, its state) at the last sample."""
        return [self.ys[nm] for nm in self.meas_names], self.cmd_raw, self.xi


def _check_state(x, scale, te, T, h):
    m = float(np.abs(x).max())
    if not m < scale:  # (also NaN)
        raise SimulationDiverged(
            f"the sampled loop diverged at t = {te:.6g} s (max |x| = {m:.3g}; T = {T:g} s, delay = {h:g} s)"
        )


def run_sampled(cl, z0, t, dist, loop, dt):
    """Run the sampled-data loop on the closed loop ``cl`` from ``z0`` (its plant and law parts).

    Returns (signals, law states (n_t, n_xi), plant states (n_t, n), stats). Besides the model's
    signals on the output grid: ``tau_cmd``, ``F_cmd`` (the law's command before the actuator) and
    ``<name>_meas`` (what the law read at the last sample: noisy, quantized, estimated rates).
    A ZOH loop whose output times fall on few offsets within the sample period (dt and T
    commensurate) runs sample to sample, the outputs reconstructed afterwards in one batch per
    offset; any other loop steps from event to event. Both are exact.
    """
    fo = cl.fo
    T, h = loop.period(dt), loop.delay
    smp = _Sampler(cl, loop, T, z0)
    x0 = np.array(z0[: fo.n_states], dtype=float)
    scale = DIVERGED * (1.0 + float(np.abs(x0).max(initial=0.0)) + abs(cl.theta_d))
    fast = loop.hold == "zoh" and np.unique(_offsets(t, T)[2]).size <= 256
    run = _run_zoh if fast else _run_events
    X, U, MEAS, CMD, XI = run(cl, x0, t, dist, loop, T, h, smp, scale)
    D = fo.D
    Dout = on_grid(dist, t)
    Yall = X @ fo.C.T + U @ D[:, [_TAU, _F]].T + Dout.T @ D[:, [_P1, _P2]].T
    sig_out = {nm: Yall[:, i] for i, nm in enumerate(fo.output_names)}
    sig_out.update(tau=U[:, 0], F=U[:, 1], p1=Dout[0], p2=Dout[1], tau_cmd=CMD[:, 0], F_cmd=CMD[:, 1])
    sig_out.update({f"{nm}_meas": MEAS[:, i] for i, nm in enumerate(smp.meas_names)})  # what the law read, held
    stats = {"loop": loop.describe(), "sample_time_used": T, "samples": smp.n_samples, "stepping": run.__name__[5:]}
    return sig_out, XI, X, stats


def _arrays(nt, n, smp):
    return (
        np.empty((nt, n)),
        np.empty((nt, 2)),
        np.zeros((nt, len(smp.meas_names))),
        np.empty((nt, 2)),
        np.empty((nt, smp.xi.size)),
    )


def _run_events(cl, x, t, dist, loop, T, h, smp, scale):
    """Event to event: samples, input switches and output times in time order (any hold, any grid)."""
    fo = cl.fo
    Bc, Bp = fo.B[:, [_TAU, _F]], fo.B[:, [_P1, _P2]]
    prop = _Propagator(fo.A, loop.hold == "foh", T)
    X, U, MEAS, CMD, XI = _arrays(t.size, fo.n_states, smp)
    cmds: list = []
    u_now, slope, t_c = np.zeros(2), np.zeros(2), 0.0
    for te, k_s, k_a, j_o in _events(float(t[-1]), T, h, t):
        delta = te - t_c
        if delta > 0:
            Phi, P1, P2 = prop(delta)
            d_mid = np.asarray(dist(t_c + 0.5 * delta), dtype=float)
            x = Phi @ x + P1 @ (Bc @ u_now + Bp @ d_mid)
            if P2 is not None:
                x = x + P2 @ (Bc @ slope)
            u_now = u_now + slope * delta
            t_c = te
        if k_s >= 0:
            _check_state(x, scale, te, T, h)
            cmds.append(smp(te, x, u_now, np.asarray(dist(te), dtype=float)))
        if k_a >= 0:
            u_now = cmds[k_a].copy()
            if loop.hold == "foh":
                slope = (cmds[k_a] - cmds[k_a - 1]) / T if k_a >= 1 else cmds[k_a] / T
        if j_o >= 0:
            X[j_o], U[j_o] = x, u_now
            MEAS[j_o], CMD[j_o], XI[j_o] = smp.held()
    return X, U, MEAS, CMD, XI


def _run_zoh(cl, x, t, dist, loop, T, h, smp, scale):
    """Sample to sample (ZOH): x_{k+1} = Φ(T)x_k + Γ_a w_a + Γ_b w_b, w = (u, p) on the two pieces of
    the period either side of the input switch at δ = h − NT; the outputs afterwards, batched by
    their offset within the period.
    """
    fo = cl.fo
    n = fo.n_states
    Bw = fo.B[:, [_TAU, _F, _P1, _P2]]
    prop = _Propagator(fo.A, False, T)
    N = math.floor(h / T + 1e-9)
    dlt = h - N * T
    if dlt <= 1e-9 * T:
        dlt = 0.0
    PhiT = prop(T)[0]
    Pb = prop(T - dlt)
    Gb = Pb[1] @ Bw
    Ga = Pb[0] @ prop(dlt)[1] @ Bw if dlt else np.zeros((n, 4))
    K = _n_samples(float(t[-1]), T)  # samples at 0, T, ..., (K-1)T
    mids = np.concatenate([np.arange(K) * T + 0.5 * dlt, np.arange(K) * T + 0.5 * (dlt + T)])
    Dm = on_grid(dist, mids)
    Da, Db = Dm[:, :K].T, Dm[:, K:].T
    XS = np.empty((K, n))
    UA, UB = np.zeros((K, 2)), np.zeros((K, 2))
    held = []
    cmds: list = []
    u_before = zero = np.zeros(2)
    Gu = np.hstack([Ga[:, :2], Gb[:, :2]])  # on (u_a, u_b)
    Pd = Da @ Ga[:, 2:].T + Db @ Gb[:, 2:].T  # the disturbance's part of every period, (K, n)
    Dk = on_grid(dist, np.arange(K) * T).T  # the disturbance at the samples
    for k in range(K):
        _check_state(x, scale, k * T, T, h)
        cmds.append(smp(k * T, x, u_before, Dk[k]))
        held.append(smp.held())
        ub = cmds[k - N] if k >= N else zero
        ua = ub if not dlt else (cmds[k - N - 1] if k > N else zero)
        XS[k], UA[k], UB[k] = x, ua, ub
        x = PhiT @ x + Gu @ np.concatenate((ua, ub)) + Pd[k]
        u_before = ub
    X, U, MEAS, CMD, XI = _arrays(t.size, n, smp)
    k_out, off, keys = _offsets(t, T)
    Wa = np.hstack([UA, Da])
    Wb = np.hstack([UB, Db])
    for key in np.unique(keys):
        sel = np.flatnonzero(keys == key)
        o = float(off[sel[0]])
        ks = k_out[sel]
        if o <= 0.0:
            X[sel], U[sel] = XS[ks], (UA[ks] if dlt else UB[ks])
            continue
        Phi_o = prop(o)[0]
        if dlt and o <= dlt:
            Ma, Mb = prop(o)[1] @ Bw, np.zeros((n, 4))
        elif dlt:
            Ma, Mb = prop(o - dlt)[0] @ prop(dlt)[1] @ Bw, prop(o - dlt)[1] @ Bw
        else:
            Ma, Mb = np.zeros((n, 4)), prop(o)[1] @ Bw
        X[sel] = XS[ks] @ Phi_o.T + Wa[ks] @ Ma.T + Wb[ks] @ Mb.T
        U[sel] = UB[ks] if (not dlt or o >= dlt) else UA[ks]
    for j, k in enumerate(k_out):
        MEAS[j], CMD[j], XI[j] = held[k]
    return X, U, MEAS, CMD, XI
