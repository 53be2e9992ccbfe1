r"""The PDE (M1)-(M4) itself as a model: exact transfer functions, zeros and closed-loop spectra
(docs/model.md §6).

In the Laplace domain, :math:`l(x,t) = \varphi(x)e^{st}` with
:math:`\varphi = \sum_j a_j\psi_j` (the scaled basis of :mod:`flexmodal.pde.boundary`), the
boundary conditions (M2)-(M4) are four rows :math:`P(s)a = (0, \tau + p_1, 0, F + p_2)`. A law
linearized at rest is :math:`(\tau, F) = K(s)\,Y(s)a` with :math:`K = C_K(sI - A_K)^{-1}B_K + D_K`
(:func:`flexmodal.controllers.linear.linearize`) and :math:`Y(s)` the measurement rows. The
closed-loop eigenvalues are the zeros of the entire function (docs/model.md eq. (P3))

.. math::

    \Delta(s) = \det\begin{pmatrix} P(s) - E D_K Y(s) & -E C_K\\ -B_K Y(s) & sI - A_K\end{pmatrix}
    \quad\text{(Krylov-normalised)},

E selecting the hub and tip rows. They are found by Newton's method from the eigenvalues of a
finite-element closed loop (a starting guess only) and **counted** by the argument principle on a
circle between the n-th and the next modulus: the count must equal the number found, else the
guesses are refined and, failing that, an error is raised.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from flexmodal.controllers.base import Controller
from flexmodal.controllers.linear import LinearizedLaw, linearize
from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.lti import abcd, sort_complex, transmission_zeros
from flexmodal.params import Manipulator, check_count, check_finite
from flexmodal.pde.boundary import SIGNALS, basis_values, lam_of, log_det, measurement_rows, plant_rows
from flexmodal.pde.exact import exact_frequencies, exact_modes
from flexmodal.pde.fem import fem_model
from flexmodal.pde.roots import distinct, gap_radius, newton_distinct, ray_seeds, winding_number, with_multiplicity

__all__ = ["PDEModel", "pde_model", "PDE_INPUTS", "PDE_OUTPUTS"]

PDE_INPUTS = ("tau", "F", "p1", "p2")
PDE_OUTPUTS = SIGNALS
_ROW = {"tau": 1, "p1": 1, "F": 3, "p2": 3}  # boundary row each input enters
_E = np.zeros((4, 2))  # (tau, F) -> hub and tip rows
_E[1, 0] = _E[3, 1] = 1.0


def _law(controller_or_law, p, theta_d) -> LinearizedLaw:
    if isinstance(controller_or_law, LinearizedLaw):
        return controller_or_law
    if not isinstance(controller_or_law, Controller):
        raise TypeError(f"controller must be a flexmodal.controllers.Controller, got {type(controller_or_law).__name__}")
    return linearize(controller_or_law, p, theta_d)


def _check_names(names, allowed, what):
    names = tuple(allowed if names is None else ([names] if isinstance(names, str) else names))
    for nm in names:
        if nm not in allowed:
            raise ValueError(f"unknown {what} {nm!r}; the PDE model has {allowed}")
    return names


def _closed_conj(roots, rtol=1e-10):
    """Upper-half-plane roots -> all roots: real ones (|Im| <= rtol |s|) once, the others with conjugates."""
    out = []
    for z in roots:
        if abs(z.imag) <= rtol * max(abs(z), 1.0):
            out.append(complex(z.real, 0.0))
        else:
            out += [complex(z.real, abs(z.imag)), complex(z.real, -abs(z.imag))]
    out = np.array(out, dtype=complex)
    return out[np.lexsort((-out.imag, out.real, np.abs(out)))] if out.size else out


def _block(p: Manipulator, law: LinearizedLaw, V, s) -> np.ndarray:
    """The closed-loop matrix of eq. (P3) at the points s: (n, 4 + n_K, 4 + n_K)."""
    nk = law.n_states
    P = plant_rows(p, V, s)
    Y = measurement_rows(p, V, s, law.signals) if law.signals else np.zeros((s.size, 0, 4))
    M = np.zeros((s.size, 4 + nk, 4 + nk), dtype=complex)
    M[:, :4, :4] = P - _E @ (law.D @ Y)
    if nk:
        M[:, :4, 4:] = -_E @ law.C
        M[:, 4:, :4] = -law.B @ Y
        M[:, 4:, 4:] = s[:, None, None] * np.eye(nk) - law.A
    return M


@dataclass(frozen=True)
class PDEModel:
    """The distributed model (M1)-(M4) of a Manipulator, evaluated exactly (docs/model.md §6).

    Not a state-space model: it answers the questions of the analyses (frequency responses,
    zeros, closed-loop eigenvalues) directly from the boundary rows. ``analysis.closed_loop_poles``,
    ``analysis.frequency_response`` and ``analysis.poles_zeros`` call its methods of the same names.
    """

    p: Manipulator
    name: str = "pde"
    description: str = "the PDE (M1)-(M4), transcendental characteristic equation"

    inputs = PDE_INPUTS
    output_names = PDE_OUTPUTS

    def has(self, name: str) -> bool:
        return name in PDE_OUTPUTS

    # --- open loop ---------------------------------------------------------------------------
    def natural_frequencies(self, n: int, hub: str = "free") -> np.ndarray:
        """The first n nonzero natural frequencies [rad/s], (F1)/(F2) (docs/model.md §4.1)."""
        return exact_frequencies(self.p, n, hub)

    def frequency_response(self, omega, inputs=None, outputs=None, sigma: float = 0.0) -> np.ndarray:
        r"""Exact :math:`H(s)`, :math:`s = \sigma + j\omega`: complex (n_outputs, n_inputs, len(omega)).

        Solves :math:`P(s)a = e_{\text{row}}` in the scaled basis (rows equilibrated) and applies the
        measurement rows: no truncation, accurate for :math:`|\lambda|` in the hundreds. s = 0 (the
        rigid body's double pole) is rejected.
        """
        inputs = _check_names(inputs, PDE_INPUTS, "input")
        outputs = _check_names(outputs, PDE_OUTPUTS, "output")
        omega = np.atleast_1d(np.asarray(omega, dtype=float))
        s = check_finite("sigma", sigma) + 1j * omega
        if np.any(s == 0):
            raise ValueError("frequency_response: s = 0 is the rigid body's pole; use omega != 0 or sigma != 0")
        V, _ = basis_values(lam_of(self.p, s))
        P = plant_rows(self.p, V, s)
        scale = np.abs(P).max(axis=2)
        rhs = np.zeros((s.size, 4, len(inputs)), dtype=complex)
        for k, nm in enumerate(inputs):
            rhs[:, _ROW[nm], k] = 1.0
        a = np.linalg.solve(P / scale[:, :, None], rhs / scale[:, :, None])  # (n_w, 4, n_in)
        Y = measurement_rows(self.p, V, s, outputs)  # (n_w, n_out, 4)
        return np.transpose(Y @ a, (1, 2, 0))

    def _zero_logf(self, input, output):
        io = _ROW[input]

        def logf(s):
            V, lf = basis_values(lam_of(self.p, s))
            P = plant_rows(self.p, V, s)
            M = P.copy()
            M[:, io] = measurement_rows(self.p, V, s, [output])[:, 0]
            return log_det(M, lf)

        return logf

    def transmission_zeros(self, input: str = "tau", output: str = "theta", n: int = 6) -> np.ndarray:
        """The n zeros of smallest modulus of the channel input -> output, complex, by modulus.

        A zero is an s where l = φ e^{st} with the output ≡ 0 solves (M1)-(M4) under the other
        input ≡ 0: the input's row of P(s) is replaced by the output row. Newton starts from the
        PDE's own axis seeds (:meth:`_zero_seeds`) and the lowest FE zeros; the argument principle
        counts them like the poles (RuntimeError if any is missing); n = 200 takes 0.6 s.
        """
        (input,) = _check_names([input], PDE_INPUTS, "input")
        (output,) = _check_names([output], PDE_OUTPUTS, "output")
        n = check_count("n", n, 1)
        logf = self._zero_logf(input, output)
        A, B, C, D = abcd(fem_model(self.p, 16), [input], [output])
        z_fe = transmission_zeros(A, B, C, D)
        z_fe = z_fe[np.isfinite(z_fe)]  # good for the lowest zeros only (see _zero_seeds)

        def guesses(level):
            return np.concatenate([z_fe, self._zero_seeds(logf, n, level)])

        return self._roots(logf, guesses, n, what=f"zeros of {input} -> {output}")

    def _zero_seeds(self, logf, n, level):
        r"""Starting guesses for the open-loop zeros from the PDE itself (docs/model.md §6.5).

        The plant is undamped and its rows are real in :math:`s^2`, so Δ is real (up to a constant
        phase) on the real and the imaginary axis, where the zeros lie (real pairs for the
        non-collocated channels, imaginary pairs for the collocated ones, a double zero at 0 for
        y(L), l_xxx(L), l_xx(0)). :func:`ray_seeds` scans s = d ω0 λ², d = 1, −1, i, at steps of 0.05 in λ
        up to λ = 2^level (2.3 n + 20): one pair per 4.4 in λ for the tan y = −tanh y family, per π
        for the frequency family, so the first level already covers n + 1 zeros. The seed 0 catches a
        zero at the origin. (A finite-element model is no use here beyond the 6th pair of
        τ → l(L): on the real axis its transfer function is a sum of modal terms that cancel to
        e^{−y}, and QZ loses all digits there, whatever the grid.)
        """
        lam = np.arange(0.05, 2.0**level * (2.3 * n + 20.0), 0.05)
        rays = [ray_seeds(logf, d * self.p.omega0 * lam**2) for d in (1.0, -1.0, 1j)]
        return np.concatenate([np.zeros(1, dtype=complex)] + rays)

    def poles(self, n: int = 40) -> np.ndarray:
        """The n open-loop eigenvalues of smallest modulus: the rigid double 0, then ±iω_k ((F2))."""
        n = check_count("n", n, 1)
        w = self.natural_frequencies(n)
        return np.concatenate([[0.0, 0.0], np.ravel(np.column_stack([1j * w, -1j * w]))])[:n].astype(complex)

    def poles_zeros(self, input: str = "tau", output: str = "theta", n: int = 10):
        """(poles, zeros) of one channel, the n of smallest modulus each, complex, by modulus.

        The open-loop poles are the rigid body's double pole at 0 and ±iω_k (hub free, (F2)).
        """
        return self.poles(n), self.transmission_zeros(input, output, n)

    def modal_form(self, n: int):
        r"""The first n elastic modes in modal coordinates: (omega, B, C).

        With the exact mass-orthonormal shapes :math:`W_r` (hub free, docs/model.md §4.2),
        :math:`\ddot\eta_r + \omega_r^2\eta_r = B_r u`: ``B`` is (n, 4) over ``PDE_INPUTS``
        (τ and p1 work on θ = W_r'(0), F and p2 on l(L) = W_r(L)); ``C`` maps each signal name to the
        (n,) values it reads on each shape (a rate reads the same value on :math:`\dot\eta_r`):
        θ = W'(0), y(L) = W(L) − LW'(0), l(L) = W(L), l_xxx(L) = W‴(L), l_xx(0) = W''(0).
        """
        n = check_count("n", n, 1)
        modes = exact_modes(self.p, n, "free")
        L = self.p.L
        d = {k: modes(np.array([0.0, L]), k)[1:] for k in range(4)}  # (n, 2): at x = 0 and x = L
        theta, lL = d[1][:, 0], d[0][:, 1]
        base = {"theta": theta, "yL": lL - L * theta, "lL": lL, "lxxx_L": d[3][:, 1], "lxx_0": d[2][:, 0]}
        C = {nm: base[nm.removesuffix("_t")] for nm in PDE_OUTPUTS}
        B = np.column_stack([theta if _ROW[u] == 1 else lL for u in PDE_INPUTS])
        return modes.omega[1:], B, C

    def first_order(self):
        """Not available: the PDE has no finite state space (raises TypeError naming the alternatives)."""
        raise TypeError("the PDE model (docs/model.md §6) has no finite state space: it cannot be simulated, "
                        "put in first-order form, balanced or used as an LQG design model. Use a discretization "
                        "(fd:N, fem:N) or a reduction for that; closed_loop_poles, frequency_response, "
                        "transmission_zeros and modal_form are answered exactly")

    # --- closed loop -------------------------------------------------------------------------
    def characteristic(self, controller, theta_d: float = 0.5):
        """log Δ(s) of the closed loop with ``controller`` (a Controller or a LinearizedLaw), vectorized."""
        law = _law(controller, self.p, theta_d)

        def logf(s):
            s = np.atleast_1d(np.asarray(s, dtype=complex))
            V, lf = basis_values(lam_of(self.p, s))
            return log_det(_block(self.p, law, V, s), lf)

        return logf

    def count_poles(self, controller, radius: float, theta_d: float = 0.5) -> int:
        """Number of closed-loop eigenvalues with |s| < radius (argument principle, docs/model.md §6.3)."""
        return winding_number(self.characteristic(controller, theta_d), check_finite("radius", radius),
                              n_start=max(1024, int(64 * np.sqrt(radius / self.p.omega0))))

    def closed_loop_poles(self, controller, n: int = 20, theta_d: float = 0.5) -> np.ndarray:
        """The n closed-loop eigenvalues of smallest modulus [1/s], complex, sorted by modulus.

        Each member of a conjugate pair is counted. The law's hidden modes (those its linearization
        neither excites nor reads, :meth:`LinearizedLaw.minimal`) are eigenvalues exactly; the others
        solve Δ(s) = 0 for the minimal K(s), refined by Newton to ~1e-14 relative, and the argument
        principle confirms that no eigenvalue of smaller modulus is missing (RuntimeError otherwise).
        """
        n = check_count("n", n, 1)
        if not isinstance(controller, Controller):
            raise TypeError(f"controller must be a flexmodal.controllers.Controller, got {type(controller).__name__}")
        law, hidden = linearize(controller, self.p, theta_d).minimal()
        logf = self.characteristic(law, theta_d)

        lin = law.as_controller()

        def guesses(level):  # the FE closed loop of the same (affine) K(s): a starting guess only
            cl = ClosedLoop(fem_model(self.p, 2**level * max(16, n)), lin, theta_d)
            J = cl.affine()[0] if cl.is_linear else cl.jacobian(np.zeros(cl.n_z))
            g = sort_complex(np.linalg.eigvals(J))
            return g[g.imag >= -1e-9 * np.maximum(np.abs(g), 1.0)][: n + 12]

        return self._roots(logf, guesses, n, what="closed-loop eigenvalues", known=hidden)

    def _roots(self, logf, guesses, n, what, known=()):
        """n roots of smallest modulus: Newton from guesses(level), level = 0, 1, 2 (each finer or
        wider), counted on a circle in a gap.

        ``known`` are roots of the product that are not zeros of logf (hidden modes), added as is.
        Only the upper half plane of the guesses is used (the roots come in conjugate pairs).
        """
        known = np.asarray(known, dtype=complex)
        last, pool = None, np.zeros(0, dtype=complex)
        for level in range(3):
            g = sort_complex(guesses(level))
            g = g[g.imag >= -1e-9 * np.maximum(np.abs(g), 1.0)]
            new = newton_distinct(logf, g, known=pool)
            # every level's roots are kept; one of each conjugate pair (Newton may cross the real axis)
            pool = distinct(np.concatenate([pool, new.real + 1j * np.abs(new.imag)]))
            found = _closed_conj(with_multiplicity(logf, pool))
            allr = np.concatenate([found, known])
            R = gap_radius(np.abs(allr), n)
            if R is None:
                continue
            inside = int(np.sum(np.abs(found) < R))
            count = winding_number(logf, R, n_start=max(1024, int(64 * np.sqrt(R / self.p.omega0))))
            last = (count, inside, R)
            if count == inside:
                return allr[np.lexsort((-allr.imag, allr.real, np.abs(allr)))][:n]
        if last is None:
            raise RuntimeError(f"PDE {what}: fewer than {n + 1} distinct roots found from the guesses")
        raise RuntimeError(f"PDE {what}: the argument principle counts {last[0]} inside |s| < {last[2]:.6g}, "
                           f"Newton found {last[1]}")

    def high_frequency_damping(self, controller, theta_d: float = 0.5) -> float:
        r"""lim Re(s) along the high-frequency branch [1/s] (docs/model.md §6.4).

        For large real λ the terms :math:`e^{-\lambda}` are dropped: Δ becomes
        :math:`A(\lambda)z + C(\lambda) + B(\lambda)/z` with :math:`z = e^{i\lambda}`, whose roots
        :math:`z(\lambda)` give the branch :math:`\lambda_k = 2\pi k - i\log z(\lambda_k)`, so
        :math:`\mathrm{Re}\,s = 2\omega_0\lambda\log|z(\lambda)| + O(\lambda^{-1})`. That is
        evaluated at λ = 1000, 2000, 4000, 8000 and extrapolated (Richardson, cubic in 1/λ); the
        least damped root family is returned, 0 when its limit is within 1e-6 ω0 of 0 (no uniform
        decay).
        """
        law = _law(controller, self.p, theta_d)
        lams = 1000.0 * 2.0 ** np.arange(4)
        r = np.array([self._branch_real_parts(law, lam) for lam in lams])  # (4, 2)
        for k in range(1, 4):  # eliminate the 1/lam^k term
            r = (2**k * r[1:] - r[:-1]) / (2**k - 1)
        val = float(np.max(r[0]))
        return 0.0 if abs(val) <= 1e-6 * self.p.omega0 else val

    def _branch_real_parts(self, law: LinearizedLaw, lam: float) -> np.ndarray:
        """2 ω0 λ log|z| for both roots z of A z² + C z + B = 0 at real λ."""
        p = self.p
        s = np.array([1j * p.omega0 * lam**2])
        vals = []
        for z in (1.0, -1.0, 1j):
            kap = lam * np.array([1, 1j, -1, -1j])
            V = np.zeros((1, 2, 4, 4), dtype=complex)
            ends = np.array([[0.0, 1.0, 1.0, 1.0], [1.0, z, 0.0, 1.0 / z]], dtype=complex)  # psi at 0, 1
            for e in (0, 1):
                for d in range(4):
                    V[0, e, d] = kap**d * ends[e]
            M = _block(p, law, V, s)
            scale = np.abs(M[0]).max(axis=1)
            vals.append(np.linalg.det(M[0] / scale[:, None]))
        d1, dm1, di = vals
        C = 0.5 * (d1 + dm1)
        ApB = 0.5 * (d1 - dm1)
        AmB = (di - C) / 1j
        A, B = 0.5 * (ApB + AmB), 0.5 * (ApB - AmB)
        z = np.roots([A, C, B]) if abs(A) > 0 else np.array([0.0])
        if z.size < 2:
            z = np.concatenate([z, z])
        return 2 * p.omega0 * lam * np.log(np.abs(z))


def pde_model(p: Manipulator) -> PDEModel:
    """The PDE model (M1)-(M4) of ``p`` (docs/model.md §6)."""
    if not isinstance(p, Manipulator):
        raise TypeError(f"pde_model needs a Manipulator, got {type(p).__name__}")
    return PDEModel(p)
