r"""The sampled loop of any ODE model with any law, lifted exactly over one sample period
(docs/spillover.md, "Delay and sampling on the ODE models").

The loop, over :math:`t \in [kT, (k+1)T)`, with the law's linearization
:math:`\dot\xi = A_K\xi + B_K y`, :math:`v = C_K\xi + D_K y`
(:func:`flexmodal.controllers.linear.linearize`):

* the measurements are sampled at kT: :math:`y_k = Cx_k + D\,u(kT^-)`. A measurement with an
  input feedthrough (the force-balance tip shear) sees the input held at that instant, i.e. the
  previous one, so there is no algebraic loop;
* the law's own dynamics are discretized exactly as the ZOH equivalent of its state equation
  driven by the sampled measurements, :math:`\xi_{k+1} = e^{A_K T}\xi_k + \int_0^T e^{A_K r}dr\,
  B_K y_k`, :math:`v_k = C_K\xi_k + D_K y_k` (the usual emulation design);
* its output is held (``hold="zoh"``: :math:`w(t) = v_j` on :math:`[jT, (j+1)T)`; ``"foh"``: the
  causal first-order hold :math:`w(t) = v_j + (t - jT)(v_j - v_{j-1})/T`, which extrapolates the
  last two samples) and applied after the delay h >= 0: :math:`u(t) = w(t - h)`.

With :math:`h = dT + \tau'`, :math:`0 \le \tau' < T`, the input on :math:`[kT, kT + \tau')` comes
from sample k - d - 1 and on :math:`[kT + \tau', (k+1)T)` from sample k - d, so with
:math:`\ell = T - \tau'`, :math:`F_1(t) = \int_0^t e^{A(t-r)}dr\,B`,
:math:`F_2(t) = \int_0^t e^{A(t-r)}r\,dr\,B` (one block matrix exponential each),

.. math::

    x_{k+1} = e^{AT}x_k + F_1(\ell)\,v_{k-d} + e^{A\ell}F_1(\tau')\,v_{k-d-1}
    \quad\text{(zoh)},

and the foh adds the slopes :math:`F_2(\ell)(v_{k-d} - v_{k-d-1})/T` and
:math:`e^{A\ell}[\ell F_1(\tau') + F_2(\tau')](v_{k-d-1} - v_{k-d-2})/T`. The state is
:math:`(x_k, \xi_k, v_{k-1}, \dots, v_{k-d-1})` (zoh; one more past input for the foh), and the
sampled poles are the eigenvalues of this one-period map: the loop is stable iff all have
modulus < 1.

A rate the model does not measure (``lxxx_L_t`` on a model whose tip shear :math:`s = c_sx + d_su`
is the payload's force balance): the continuous fold defines it implicitly through the input's
rate, which a sampled law cannot implement. ``tip_rate="measured"`` (default) refuses it;
``tip_rate="difference"`` uses the backward difference of the sampled shear,
:math:`(s_k - s_{k-1})/T` (the previous sample kept as one more state). On such a model that
difference feeds :math:`m d_s (v_{k-1} - v_{k-2})/T` back into F, with a root near
:math:`m d_s/T`: unstable for small T, the sampled face of the zero delay margin of
:mod:`flexmodal.analysis.delay`. On the models that measure the rate (``fd:N/node``, modal) it is
an exact measurement.

This module also holds the :class:`Loop` both analyses read: the plant on the law's signals and
the law's minimal K(s) (:func:`loop_of`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

from flexmodal.analysis.linearize import closed_loop_poles
from flexmodal.controllers.base import Controller
from flexmodal.controllers.linear import LinearizedLaw, linearize
from flexmodal.lti import equilibrate
from flexmodal.params import check_choice, check_finite, check_model, check_positive, check_size

__all__ = ["Loop", "SampledPoles", "check_ode_model", "lift", "loop_of", "max_sample_time", "sampled_poles"]

#: output holds of :func:`sampled_poles`
HOLDS = ("zoh", "foh")
#: how a sampled law gets ``lxxx_L_t`` on a model without that measurement
TIP_RATES = ("measured", "difference")
#: the lifted state holds d + 1 past inputs (2 states each); its eigenproblem grows like the cube
MAX_DELAY_SAMPLES = 500
#: max_sample_time scans a delayed loop from T = delay / SCAN_DELAY_SAMPLES upward
SCAN_DELAY_SAMPLES = 100
#: max |z|^2 - 1 within DECIDED eps ||X|| (X: the plant and law block of the map minus I,
#: balanced) is not decided
DECIDED = 1e3
#: a resonance couples to the loop resolvably if its residue exceeds RESOLUTION eps ||A||
RESOLUTION = 1e4


def check_ode_model(model):
    """``model`` if it is a finite (ODE) flexmodal model; the PDE model is refused by name."""
    if callable(getattr(model, "closed_loop_poles", None)) and not callable(getattr(model, "first_order", None)):
        raise TypeError(
            "the sampled-data lifting needs a finite state (fd, fem, amm, galerkin, balanced); the PDE's "
            "sample-time limit is the converged limit over finite-element refinement: "
            "flexmodal.analysis.converged_sample_time(p, law); its delayed spectrum is "
            "flexmodal.pde_model(p).closed_loop_poles(law, delay=h, box=(re_min, omega_max))"
        )
    return check_model(model)


def _clean(X: np.ndarray) -> np.ndarray:
    X = np.array(X, dtype=float)
    X[np.abs(X) < 1e-12 * max(1.0, np.abs(X).max(initial=0.0))] = 0.0
    return X


@dataclass(frozen=True, eq=False)
class Loop:
    r"""The pieces of :math:`L(s) = K(s)G(s)`: the plant from (τ, F) to the law's ``signals``,
    :math:`G(s) = C(sI - A)^{-1}B + D + sE`, and the law's minimal K(s).

    Attributes
    ----------
    A, B, C, D, E : numpy.ndarray
        (n, n), (n, 2), (n_y, n), (n_y, 2), (n_y, 2); E is nonzero only on a rate the model does
        not measure, taken as s times a shear with input feedthrough.
    law : LinearizedLaw
        K(s) on ``law.signals`` (the rows of C).
    rate : int or None
        Row of ``lxxx_L_t`` when it is derived as s times ``lxxx_L`` (None if every signal is
        measured).
    hidden : numpy.ndarray
        Eigenvalues of the law that K(s) does not show (uncontrollable or unobservable), unchanged
        by a delay of its output.
    name : str
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    E: np.ndarray
    law: LinearizedLaw
    rate: int | None = None
    hidden: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=complex))
    name: str = "loop"
    _cache: dict = field(default_factory=dict, repr=False)

    def modal(self):
        r"""Block-diagonal form of the plant: (T11, C1, B1, lam, CV, WB) with
        :math:`C(sI - A)^{-1}B = C_1(sI - T_{11})^{-1}B_1 + \sum_k CV_{:k} WB_{k:}/(s - \lambda_k)`.
        """
        if "modal" not in self._cache:
            self._cache["modal"] = _block_modal(self.A, self.B, self.C)
        return self._cache["modal"]

    @property
    def eigenvalue_noise(self) -> float:
        """RESOLUTION eps ||A|| (A equilibrated) [1/s]: a loop residue of a resonance below it is
        not resolved (the round-off in the eigenvalue itself is about 100 times smaller).
        """
        return RESOLUTION * np.finfo(float).eps * float(np.linalg.norm(equilibrate(self.A, self.B, self.C)[0], 2))

    def plant(self, s, derivative: bool = False, pole=None, delta=None):
        """G(s) at the points s: complex (len(s), n_y, 2); with ``derivative`` (G, dG/ds).

        With ``pole`` = k, s = i(Im λ_k + ``delta``) and the k-th modal term is evaluated as
        1/(i δ - Re λ_k), exact however small δ is (a resonance's own coordinate).
        """
        G, dG, _ = self._plant(s, derivative, pole, delta)
        return (G, dG) if derivative else G

    def _plant(self, s, derivative, pole, delta):
        T11, C1, B1, lam, CV, WB = self.modal()
        if pole is not None:
            delta = np.atleast_1d(np.asarray(delta, dtype=float))
            s = 1j * (lam[pole].imag + delta)
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        r = 1.0 / (s[:, None] - lam[None, :])
        if pole is not None:
            r[:, pole] = 1.0 / (1j * delta - lam[pole].real)
        G = np.einsum("ik,wk,kj->wij", CV, r, WB) + self.D + s[:, None, None] * self.E
        dG = -np.einsum("ik,wk,kj->wij", CV, r * r, WB) + self.E if derivative else None
        if T11.shape[0]:
            R = np.linalg.inv(s[:, None, None] * np.eye(T11.shape[0]) - T11)
            G += C1 @ R @ B1
            if derivative:
                dG -= C1 @ R @ R @ B1
        return G, dG, s

    def transfer(self, s, derivative: bool = False, pole=None, delta=None):
        """L(s) = K(s) G(s): complex (len(s), 2, 2); with ``derivative`` (L, dL/ds).
        ``pole`` and ``delta`` as in :meth:`plant`.
        """
        K = self.law
        G, dG, s = self._plant(s, derivative, pole, delta)
        Ks = K.transfer(s)
        if not derivative:
            return Ks @ G
        dK = np.zeros((s.size, 2, len(K.signals)), dtype=complex)
        if K.n_states:
            R = np.linalg.inv(s[:, None, None] * np.eye(K.n_states) - K.A)
            dK = -K.C @ R @ R @ K.B
        return Ks @ G, dK @ G + Ks @ dG


def _block_modal(A, B, C):
    """See :meth:`Loop.modal`; equilibrated first (LAPACK gebal), eigenvalues below 1e-6 of the
    spectral radius kept in the Schur block T11.
    """
    A, B, C = equilibrate(A, B, C)
    n = A.shape[0]
    if n == 0:
        z = np.zeros((0, 0), dtype=complex)
        return z, np.zeros((C.shape[0], 0)), np.zeros((0, B.shape[1])), np.zeros(0), C[:, :0], B[:0]
    rho = float(np.abs(np.linalg.eigvals(A)).max())
    tol = 1e-6 * max(rho, 1e-300)
    T, Z, k = sla.schur(A.astype(complex), output="complex", sort=lambda x: abs(x) <= tol)
    T11, T12, T22 = T[:k, :k], T[:k, k:], T[k:, k:]
    X = sla.solve_sylvester(T11, -T22, -T12) if k and k < n else np.zeros((k, n - k), dtype=complex)
    lam, W = np.linalg.eig(T22)
    CZ, BZ = C @ Z, Z.conj().T @ B
    C1, B1 = CZ[:, :k], BZ[:k] - X @ BZ[k:]
    CV = (C1 @ X + CZ[:, k:]) @ W
    WB = np.linalg.solve(W, BZ[k:])
    return T11, C1, B1, lam, CV, WB


def loop_of(model, law: Controller, theta_d: float = 0.5) -> Loop:
    """The :class:`Loop` of ``law`` linearized at θ = ``theta_d`` on ``model``'s first-order form.

    Every signal the law reads is a row of the model, except ``lxxx_L_t`` on a model without that
    measurement, which is s times ``lxxx_L`` (module docstring).
    """
    fo = check_ode_model(model).first_order()
    K, hidden = linearize(law, fo.p, theta_d).minimal()
    Df = _clean(fo.D)
    A, Bu = fo.A, fo.B[:, :2]
    rows: list[tuple] = []  # (C row, D row, E row) of each signal
    rate = None
    for j, sig in enumerate(K.signals):
        if sig in fo.output_names:
            i = fo.index(sig)
            rows.append((fo.C[i], Df[i, :2], np.zeros(2)))
        elif sig == "lxxx_L_t" and "lxxx_L" in fo.output_names:
            i = fo.index("lxxx_L")
            rate = j
            rows.append((fo.C[i] @ A, _clean(fo.C[i] @ Bu), Df[i, :2]))
        else:
            raise ValueError(
                f"law {type(law).__name__} reads {sig!r}, which model {fo.name!r} does not measure "
                f"(it has {list(fo.output_names)})"
            )
    ny = len(K.signals)
    return Loop(
        A,
        Bu,
        np.reshape([r[0] for r in rows], (ny, fo.n_states)),
        np.reshape([r[1] for r in rows], (ny, 2)),
        np.reshape([r[2] for r in rows], (ny, 2)),
        K,
        rate,
        hidden,
        f"{fo.name} + {type(law).__name__}",
    )


@dataclass(frozen=True)
class SampledPoles:
    r"""Eigenvalues of the one-period map of the sampled loop (:func:`sampled_poles`).

    Attributes
    ----------
    eigenvalues : numpy.ndarray
        Complex, by modulus (largest first); the law's modes hidden from K(s) (their ZOH
        equivalents :math:`e^{\lambda T}`) included.
    moduli : numpy.ndarray
    max_modulus : float
        Largest modulus, a hidden law mode at exactly z = 1 (a free adaptive estimate) skipped.
    stable : bool
        ``max_modulus < 1``.
    decided : bool
        Whether :math:`|\max|z|^2 - 1| > 10^3\epsilon\|X\|_1`, X the plant and law block of the
        balanced map minus I (``DECIDED``); closer to 1 the verdict is round-off. The map minus I
        is formed without cancellation: on ``fd:100/node`` BoundaryPD without m l_xxxt (slowest
        decay 8.9e-6 1/s) is decided at T = 1e-8 s (|z|^2 = 1 - 4.4e-14), JointPD (2e-10 1/s) is not.
    sample_time, delay : float
        T and h [s].
    delay_samples : int
        d, the whole samples of the delay; ``fraction`` = (h - dT)/T.
    fraction : float
    hold, tip_rate : str
    n_states : int
        Size of the lifted state.
    """

    eigenvalues: np.ndarray
    moduli: np.ndarray
    max_modulus: float
    stable: bool
    decided: bool
    sample_time: float
    delay: float
    delay_samples: int
    fraction: float
    hold: str
    tip_rate: str
    n_states: int

    def continuous(self) -> np.ndarray:
        """log(z)/T [1/s] of the nonzero eigenvalues (principal branch): the equivalent rates."""
        z = self.eigenvalues[self.eigenvalues != 0]
        return np.log(z) / self.sample_time


def _check(sample_time, delay, hold, tip_rate):
    T = check_positive("sample_time", sample_time)
    h = check_positive("delay", delay, allow_zero=True)
    return T, h, check_choice("hold", hold, HOLDS), check_choice("tip_rate", tip_rate, TIP_RATES)


def _split(T: float, h: float) -> tuple[int, float]:
    """(d, tau') with h = d T + tau', 0 <= tau' < T (tau' within 1e-12 T of 0 or T is rounded)."""
    d = math.floor(h / T)
    tau = h - d * T
    if tau > T * (1 - 1e-12):
        d, tau = d + 1, 0.0
    elif tau < 1e-12 * T:
        tau = 0.0
    return d, tau


def _integrals(A, B, t):
    r"""(Ψ(t), F1(t), F2(t)) with :math:`\Psi(t) = \int_0^t e^{Ar}dr` (so :math:`e^{At} = I + A\Psi`
    without the cancellation of :math:`e^{At} - I`), from one block matrix exponential.
    """
    n, m = B.shape
    M = np.zeros((2 * n + 2 * m, 2 * n + 2 * m))
    M[:n, :n], M[:n, n : n + m], M[n : n + m, n + m : n + 2 * m], M[:n, n + 2 * m :] = A, B, np.eye(m), np.eye(n)
    E = sla.expm(M * t)
    return E[:n, n + 2 * m :], E[:n, n : n + m], E[:n, n + m : n + 2 * m]


def lift(loop: Loop, sample_time, delay=0.0, hold="zoh", tip_rate="measured", minus_identity=False) -> np.ndarray:
    r"""The one-period map of the sampled loop of a :class:`Loop`
    (module docstring) on the state :math:`(x_k, \xi_k, [s_{k-1}], v_{k-1}, \dots, v_{k-N})`,
    N = d + 1 (zoh) or d + 2 (foh); computed in the plant's equilibrated coordinates (LAPACK
    gebal) and returned in the physical ones. With ``minus_identity`` the map minus I, formed
    without cancellation (:math:`e^{AT} - I = A\Psi(T)`), so that a modulus 1 - O(10^{-14}) is
    still resolved.

    Raises
    ------
    ValueError
        For T <= 0, h < 0, non-finite values, an unknown hold or tip_rate, more than
        ``MAX_DELAY_SAMPLES`` whole samples of delay, and a rate the model does not measure under
        ``tip_rate="measured"``.
    """
    T, h, hold, tip_rate = _check(sample_time, delay, hold, tip_rate)
    d, tau = _split(T, h)
    check_size("delay/sample_time + 1", d + 1, MAX_DELAY_SAMPLES, why="each sample of delay adds 2 states")
    K = loop.law
    sig = K.signals
    jr = sig.index("lxxx_L_t") if "lxxx_L_t" in sig else None
    diff = jr is not None and tip_rate == "difference"
    if diff and "lxxx_L" not in sig:
        raise ValueError("tip_rate='difference' needs the law to read lxxx_L (its samples are differenced)")
    if not diff and np.any(loop.E != 0.0):
        raise ValueError(
            f"{loop.name}: the law reads lxxx_L_t, which this model does not measure (its tip shear is the "
            "payload's force balance, with an input feedthrough); a sampled law cannot take that rate. "
            "Use tip_shear='node' (spec 'fd:N/node'), a model that measures the rate, a law without the "
            "rate (tip_rate_term=False), or tip_rate='difference' (backward difference of the sampled shear)"
        )
    _, (S, _) = sla.matrix_balance(loop.A, permute=False, separate=True)  # x = S x_s (LAPACK gebal)
    A, B, C = loop.A * S[None, :] / S[:, None], loop.B / S[:, None], loop.C * S[None, :]
    D = loop.D
    n, nk, ny = A.shape[0], K.n_states, len(sig)
    N = d + (1 if hold == "zoh" else 2)
    ix, ik, isg = 0, n, n + nk
    iv = isg + (1 if diff else 0)
    dim = iv + 2 * N

    def sel(j):  # v_{k-j}, j = 1..N
        Sj = np.zeros((2, dim))
        Sj[:, iv + 2 * (j - 1) : iv + 2 * j] = np.eye(2)
        return Sj

    ell = T - tau
    u_pre = sel(d + 1) if hold == "zoh" else sel(d + 1) + (ell / T) * (sel(d + 1) - sel(d + 2))
    Y = np.zeros((ny, dim))
    Y[:, ix : ix + n] = C
    Y += D @ u_pre
    if diff:
        js = sig.index("lxxx_L")
        s_row = Y[js].copy()
        Y[jr] = s_row / T
        Y[jr, isg] -= 1.0 / T
    V = K.D @ Y
    V[:, ik : ik + nk] += K.C

    def v(j):
        return V if j == 0 else sel(j)

    Psi_l, F1l, F2l = _integrals(A, B, ell)
    zero = np.zeros((n, 2))
    Psi_t, F1t, F2t = _integrals(A, B, tau) if tau > 0 else (np.zeros((n, n)), zero, zero)
    Phi_l = np.eye(n) + A @ Psi_l
    X = np.zeros((dim, dim))  # the map minus the identity, each block without cancellation
    xr = np.zeros((n, dim))
    xr[:, ix : ix + n] = A @ Psi_l + A @ Psi_t + (A @ Psi_l) @ (A @ Psi_t)
    xr += F1l @ v(d) + Phi_l @ F1t @ v(d + 1)
    if hold == "foh":
        xr += (F2l @ (v(d) - v(d + 1)) + Phi_l @ (ell * F1t + F2t) @ (v(d + 1) - v(d + 2))) / T
    X[ix : ix + n] = xr
    if nk:
        Psi_K, G_K, _ = _integrals(K.A, K.B, T)
        X[ik : ik + nk] = G_K @ Y
        X[ik : ik + nk, ik : ik + nk] += K.A @ Psi_K
    if diff:
        X[isg] = s_row
        X[isg, isg] -= 1.0
    X[iv : iv + 2] = V
    for j in range(1, N):
        X[iv + 2 * j : iv + 2 * j + 2] = sel(j)
    X[np.arange(iv, dim), np.arange(iv, dim)] -= 1.0
    X[:n] *= S[:, None]  # back to the physical plant coordinates
    X[:, :n] /= S[None, :]
    return X if minus_identity else X + np.eye(dim)


def _poles(loop: Loop, T, h, hold, tip_rate) -> SampledPoles:
    X = lift(loop, T, h, hold, tip_rate, minus_identity=True)
    nu = np.linalg.eigvals(X)  # z = 1 + nu: |z|^2 - 1 = 2 Re nu + |nu|^2, without cancellation
    hid = np.asarray(loop.hidden, dtype=complex)
    nu_h = np.expm1(hid * T)[hid != 0]  # a free estimate (exactly 0) is skipped
    g = np.concatenate([2 * nu.real + np.abs(nu) ** 2, 2 * nu_h.real + np.abs(nu_h) ** 2])
    gmax = float(g.max(initial=-1.0))
    m = loop.A.shape[0] + loop.law.n_states  # the plant and law block sets the eigenvalues near z = 1
    scale = float(np.abs(sla.matrix_balance(X[:m, :m], permute=False)[0]).sum(axis=0).max())
    decided = bool(abs(gmax) > DECIDED * np.finfo(float).eps * scale)
    z_all = np.concatenate([1.0 + nu, np.exp(hid * T)])
    order = np.argsort(-np.abs(z_all), kind="stable")
    zs, mx = z_all[order], math.sqrt(max(0.0, 1.0 + gmax))
    d, tau = _split(T, h)
    return SampledPoles(zs, np.abs(zs), mx, gmax < 0, decided, T, h, d, tau / T, hold, tip_rate, X.shape[0])


def sampled_poles(
    model, law: Controller, sample_time, delay=0.0, theta_d=0.5, hold="zoh", tip_rate="measured"
) -> SampledPoles:
    """Eigenvalues of the exact one-period lifting of the sampled, delayed loop.

    Parameters
    ----------
    model : SecondOrderSystem or FirstOrderSystem
        An ODE model (the PDE model is refused: use :func:`converged_sample_time`).
    law : Controller
        Linearized at rest at ``theta_d``; its dynamics discretized as the ZOH equivalent of its
        state equation (emulation).
    sample_time : float
        T > 0 [s].
    delay : float
        h >= 0 [s] from the sample to the applied input; any value, not only multiples of T.
    theta_d : float
        Hub set-point [rad].
    hold : {"zoh", "foh"}
        Zero-order hold, or the causal first-order hold (module docstring).
    tip_rate : {"measured", "difference"}
        How the law gets ``lxxx_L_t``: measured (refused on a model without that measurement), or
        the backward difference of the sampled ``lxxx_L``.

    Returns
    -------
    SampledPoles
    """
    model = check_ode_model(model)
    T, h, hold, tip_rate = _check(sample_time, delay, hold, tip_rate)
    theta_d = check_finite("theta_d", theta_d)
    return _poles(loop_of(model, law, theta_d), T, h, hold, tip_rate)


def max_sample_time(model, law: Controller, delay=0.0, theta_d=0.5, hold="zoh", tip_rate="measured") -> float:
    r"""The largest T [s] of the first stable interval of sample times, searched from small T up.

    The scan starts at :math:`T_0 = 10^{-3}/\max|\lambda|` over the oscillatory eigenvalues of
    the undelayed closed loop and the plant (real ones do not alias; with a delay, at least
    ``delay / SCAN_DELAY_SAMPLES``), grows T
    by factors of 1.25 until a sampled pole leaves the unit disk (checking as well, in between, the
    aliasing sample times kπ/|Im s_j| of the weakly damped closed-loop modes, where an unstable
    window narrower than the factor opens), and bisects between the last
    stable and the first unstable T to a relative 1e-6. The stability region in T need not be an
    interval (a mode can lose its aliasing resonance at larger T); the answer is the first loss
    of stability from small T: every T in the scanned grid below it is stable. Returns 0.0 if
    the loop is unstable already at T_0 (e.g. the backward-differenced rate on a force-balance
    shear, or a delay beyond the continuous delay margin), and ``inf`` if it stays stable up to
    1000 periods of the slowest nonzero closed-loop pole. A verdict within round-off of 1
    (:attr:`SampledPoles.decided`) counts as unstable, except at T_0, where it raises ValueError:
    the loop is marginal at that resolution (e.g. JointPD on ``fd:100/node``, whose top modes
    decay at 2e-10 1/s).
    """
    model = check_ode_model(model)
    _, h, hold, tip_rate = _check(1.0, delay, hold, tip_rate)
    theta_d = check_finite("theta_d", theta_d)
    loop = loop_of(model, law, theta_d)
    lam = np.concatenate([closed_loop_poles(model, law, theta_d), np.linalg.eigvals(loop.A)])
    mod = np.abs(lam)
    rho = float(mod.max())
    slow = float(mod[mod > 1e-9 * rho].min(initial=rho))
    # the scan starts a thousandth of the fastest oscillation's period below: real eigenvalues do not
    # alias, and a stiff real one (a Kelvin-Voigt beam's overdamped top modes, -c omega^2) would put
    # T_0 where the lifted map is 1 to round-off (an undecidable or spurious verdict)
    osc = mod[np.abs(lam.imag) > 1e-6 * mod]
    T = 1e-3 / (float(osc.max()) if osc.size else rho)
    if h > 0:
        T = max(T, h / SCAN_DELAY_SAMPLES)
    T_cap = 1e3 * 2 * np.pi / slow

    def stable(t):  # an undecided verdict counts as unstable (conservative, next to the boundary)
        r = _poles(loop, t, h, hold, tip_rate)
        return r.stable and r.decided

    first = _poles(loop, T, h, hold, tip_rate)
    if not first.decided:
        raise ValueError(
            f"{loop.name}: at the smallest sample time scanned, T = {T:.3g} s, the largest sampled modulus "
            "is within round-off of 1: the loop is marginal at this resolution (see its slowest decay, "
            "flexmodal.analysis.closed_loop_poles); max_sample_time cannot decide"
        )
    if not first.stable:
        return 0.0
    # aliasing: a weakly damped closed-loop mode s_j folds onto its mirror where |Im s_j| T = k pi,
    # and an unstable window of T opens around there, possibly narrower than the factor 1.25; those
    # T (of the modes with |Re s_j| T < 1 there) are scanned as well
    cl_osc = lam[(lam.imag > 1e-6 * mod)]
    while True:
        T_next = 1.25 * T
        if T_next > T_cap:
            return math.inf
        k_lo, k_hi = np.ceil(cl_osc.imag * T / np.pi), np.floor(cl_osc.imag * T_next / np.pi)
        alias = [
            k * np.pi / w
            for w, a_, lo, hi in zip(cl_osc.imag, -cl_osc.real, k_lo, k_hi, strict=True)
            for k in np.arange(max(lo, 1.0), hi + 1.0)
            if a_ * k * np.pi / w < 1.0
        ]
        bad = next((ta for ta in sorted(alias) if T < ta < T_next and not stable(ta)), None)
        if bad is not None:
            T_next = bad
            break
        if not stable(T_next):
            break
        T = T_next
    a, b = T, T_next
    while b - a > 1e-6 * b:
        c = 0.5 * (a + b)
        a, b = (c, b) if stable(c) else (a, c)
    return a
