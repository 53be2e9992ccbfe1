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

from flexmodal.controllers.base import Controller, OpenLoop
from flexmodal.controllers.linear import LinearizedLaw, linearize
from flexmodal.damping import first_ratios, oscillatory
from flexmodal.engine.closed_loop import ClosedLoop
from flexmodal.lti import abcd, check_omega, sort_complex, transmission_zeros
from flexmodal.margins import DelayMargin
from flexmodal.params import (
    Manipulator,
    check_count,
    check_finite,
    check_hub,
    check_names,
    check_range,
    check_size,
    check_undamped,
)
from flexmodal.pde.boundary import (
    SIGNALS,
    basis_values,
    closed_loop_block,
    lam_of,
    log_det,
    plant_rows,
    response_rows,
)
from flexmodal.pde.branch import branch_damping
from flexmodal.pde.delayed import box_poles, check_box
from flexmodal.pde.delayed import delay_margin as pde_delay_margin
from flexmodal.pde.exact import exact_frequencies, exact_modes
from flexmodal.pde.fem import MAX_ELEMENTS, fem_model
from flexmodal.pde.roots import (
    distinct,
    fan_seeds,
    gap_radius,
    newton_distinct,
    ray_seeds,
    winding_number,
    with_conjugates,
    with_multiplicity,
)

__all__ = ["PDE_INPUTS", "PDE_OUTPUTS", "PDEModel", "pde_model"]

PDE_INPUTS = ("tau", "F", "p1", "p2")
PDE_OUTPUTS = SIGNALS
_ROW = {"tau": 1, "p1": 1, "F": 3, "p2": 3}  # boundary row each input enters
_BLOCK = 4096  # frequencies per block of frequency_response
#: Largest n of closed_loop_poles: its finite-element starting guess (max(16, n) elements) is a
#: dense eigenproblem of 4n + 2 states, whose cost grows like n^3 (Table 1, one BLAS thread:
#: n = 160, 320, 400, 640 took 0.5, 1.5, 4.0, 9.0 s).
MAX_POLES = 400
#: Largest n of transmission_zeros (n = 400 took 1.2-2.3 s on five channels); from n = 440 on the
#: real-axis zeros of the non-collocated channels are not resolved in double precision (_LAM_REAL).
MAX_ZEROS = 400
#: Largest radius of count_poles, as |lambda| = sqrt(R / omega0): its circle takes 64 |lambda|
#: samples or more (|lambda| = 2000, R = 4e6 omega0: 1276 eigenvalues of JointPD inside, about 1 s).
MAX_COUNT_LAMBDA = 2000.0
_LAM_REAL = 980.0  # |lambda| resolved on the real axis: e^(-lambda/sqrt 2) >= 1e-301


def _law(controller_or_law, p, theta_d) -> LinearizedLaw:
    if isinstance(controller_or_law, LinearizedLaw):
        return controller_or_law
    if not isinstance(controller_or_law, Controller):
        raise TypeError(
            f"controller must be a flexmodal.controllers.Controller, got {type(controller_or_law).__name__}"
        )
    return linearize(controller_or_law, p, theta_d)


def _inputs(name, value):
    """Input names (None: all), as check_names: ValueError for an unknown one."""
    return check_names(name, PDE_INPUTS if value is None else value, PDE_INPUTS, "input")


def _outputs(name, value):
    """Measurement names (None: all); an unknown one is a KeyError, as in FirstOrderSystem.index."""
    names = check_names(name, PDE_OUTPUTS if value is None else value, None, "output")
    for nm in names:
        if nm not in PDE_OUTPUTS:
            raise KeyError(f"model 'pde' has no measurement {nm!r} (in {name}); it has {PDE_OUTPUTS}")
    return names


def _one(names, name):
    if len(names) != 1:
        raise ValueError(f"{name} must be one name, got {names}")
    return names[0]


def _closed_conj(roots):
    """All roots from the upper-half-plane ones (:func:`with_conjugates`), by modulus."""
    out = with_conjugates(roots)
    return out[np.lexsort((-out.imag, out.real, np.abs(out)))] if out.size else out


def _fe_guesses(p: Manipulator, n_elements: int, law: Controller, theta_d) -> np.ndarray:
    """Eigenvalues of the FE closed loop, starting guesses only: flux tip shear (the tip-rate term
    folded), or, where the engine cannot fold it (the feedthrough vanishes: a heavy payload, a
    massless beam), the element shear, which measures the rate itself. Empty where the FE model of
    these parameters is not resolved in double precision (the count then decides on the others).
    """
    try:
        try:
            cl = ClosedLoop(fem_model(p, n_elements), law, theta_d)
        except ValueError:
            cl = ClosedLoop(fem_model(p, n_elements, tip_shear="element"), law, theta_d)
        J = cl.affine()[0] if cl.is_linear else cl.jacobian(np.zeros(cl.n_z))
        return np.linalg.eigvals(J) if np.all(np.isfinite(J)) else np.zeros(0, dtype=complex)
    except (ValueError, np.linalg.LinAlgError):
        return np.zeros(0, dtype=complex)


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
        """The first n nonzero natural frequencies [rad/s], (F1)/(F2) (docs/model.md §4.1).

        Those of the undamped beam, as on every model (its damping is left out;
        :meth:`damping_ratios` gives the damped modes' ratios).
        """
        return exact_frequencies(self.p.undamped(), n, hub)

    def damping_ratios(self, n: int, hub: str = "free") -> np.ndarray:
        """Damping ratios −Re s/|s| of the n lowest oscillatory open-loop eigenvalues, exact.

        The eigenvalues are the roots of the damped boundary determinant (eq. (P1d), hub free, or
        θ ≡ 0 with ``hub="clamped"``), ordered by |s|; real ones (the rigid mode, overdamped
        modes) have no ratio (docs/model.md §6.6). Zeros for the undamped beam.
        """
        n = check_count("n", n, 1)
        if check_hub(hub) == "free":
            lam = self.poles(2 * n + 4)
        else:
            lam = self.transmission_zeros("F", "theta", 2 * n + 4)  # theta == 0: the clamped hub's modes
        return first_ratios(oscillatory(lam)[1], n, f"pde (first {2 * n + 4} roots)")

    def frequency_response(self, omega, inputs=None, outputs=None, sigma: float = 0.0) -> np.ndarray:
        r"""Exact :math:`H(s)`, :math:`s = \sigma + j\omega`: complex (n_outputs, n_inputs, len(omega)).

        Solves :math:`P(s)a = e_{\text{row}}` in the scaled basis (rows equilibrated) and reads the
        outputs with :func:`~flexmodal.pde.boundary.response_rows` (each boundary quantity blended
        with its force balance): no truncation, accurate to round-off for every mass ratio
        (reciprocity θ/F = l(L)/τ to 3e-15 for ι = I_m/(ρL³) from 1e-6 to 1e10, docs/model.md
        §6.5). ``omega`` must be real and finite (a scalar or 1-D); s = 0 (the rigid body's double
        pole) is rejected. Evaluated in blocks of 4096 frequencies (bounded memory).
        """
        inputs = _inputs("inputs", inputs)
        outputs = _outputs("outputs", outputs)
        omega = check_omega(omega)
        s = check_finite("sigma", sigma) + 1j * omega
        if np.any(s == 0):
            raise ValueError("frequency_response: s = 0 is the rigid body's pole; use omega != 0 or sigma != 0")
        return self.transfer(s, inputs, outputs)

    def transfer(self, s, inputs=None, outputs=None) -> np.ndarray:
        """Exact H(s) at complex points s (any real parts): (n_outputs, n_inputs, len(s)).

        As :meth:`frequency_response` (the same rows and blend), at arbitrary s ≠ 0 (and
        s ≠ −1/c, the Kelvin–Voigt singular point); evaluated in blocks of 4096 points.
        """
        inputs = _inputs("inputs", inputs)
        outputs = _outputs("outputs", outputs)
        s = np.atleast_1d(np.asarray(s, dtype=complex))
        if s.ndim != 1 or not np.all(np.isfinite(s)):
            raise ValueError("transfer: s must be a finite scalar or 1-D array")
        if np.any(s == 0):
            raise ValueError("transfer: s = 0 is the rigid body's pole")
        H = np.empty((len(outputs), len(inputs), s.size), dtype=complex)
        for k in range(0, s.size, _BLOCK):
            H[:, :, k : k + _BLOCK] = self._response(s[k : k + _BLOCK], inputs, outputs)
        return H

    def _response(self, s, inputs, outputs) -> np.ndarray:
        lam = lam_of(self.p, s)
        V, _ = basis_values(lam)
        P = plant_rows(self.p, V, s)
        scale = np.abs(P).max(axis=2)
        rhs = np.zeros((s.size, 4, len(inputs)), dtype=complex)
        for k, nm in enumerate(inputs):
            rhs[:, _ROW[nm], k] = 1.0
        a = np.linalg.solve(P / scale[:, :, None], rhs / scale[:, :, None])  # (n_w, 4, n_in)
        R, G = response_rows(self.p, V, lam, s, outputs)  # (n_w, n_out, 4), (n_w, n_out, 2)
        return np.transpose(R @ a + G @ rhs[:, [1, 3]], (1, 2, 0))

    def _zero_logf(self, input, output):
        """Log Δ of the zero problem: the input's row of P(s) replaced by the output's row.

        The output row is the blend of :func:`~flexmodal.pde.boundary.response_rows` plus its
        feedthrough times the replaced row: the direct reading on the input's boundary, the balance
        (a multiple of the other boundary's row added: the determinant is unchanged) on the other.
        So θ under a heavy hub on F -> θ, or l(L) under a heavy payload on τ -> l(L), is not a
        difference of O(1) terms (docs/model.md §6.5).
        """
        io, ib = _ROW[input], (0 if _ROW[input] == 1 else 1)

        def logf(s):
            lam = lam_of(self.p, s)
            V, lf = basis_values(lam)
            P = plant_rows(self.p, V, s)
            R, G = response_rows(self.p, V, lam, s, [output])
            M = P.copy()
            M[:, io] = R[:, 0] + G[:, 0, ib][:, None] * P[:, io]
            return log_det(M, lf)

        return logf

    def transmission_zeros(self, input: str = "tau", output: str = "theta", n: int = 6) -> np.ndarray:
        """The n zeros of smallest modulus of the channel input -> output, complex, by modulus.

        A zero is an s where l = φ e^{st} with the output ≡ 0 solves (M1)-(M4) under the other
        input ≡ 0: the input's row of P(s) is replaced by the output row. Newton starts from the
        PDE's own axis seeds (:meth:`_zero_seeds`) and the lowest FE zeros; the argument principle
        counts them like the poles (RuntimeError if any is missing); n = 400 (the limit,
        :data:`MAX_ZEROS`) takes about 2 s.
        """
        input = _one(_inputs("input", input), "input")
        output = _one(_outputs("output", output), "output")
        n = check_size(
            "n",
            n,
            MAX_ZEROS,
            1,
            "400 zeros take about 2 s; past about 440 the real-axis zeros of "
            "tau -> lL, F -> theta, tau -> lxxx_L and F -> lxx_0 are not resolved in double precision",
        )
        logf = self._zero_logf(input, output)
        try:  # the lowest FE zeros: extra guesses only (see _zero_seeds), dropped where FE fails
            z_fe = transmission_zeros(*abcd(fem_model(self.p, 16), [input], [output]))
        except (ValueError, np.linalg.LinAlgError):
            z_fe = np.zeros(0, dtype=complex)
        z_fe = z_fe[np.isfinite(z_fe)]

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
        e^{−y}, and QZ loses all digits there, whatever the grid.) The real rays stop at
        λ = 980: there every e^{κ} is e^{±λ/√2}, and a channel with three conditions at one end
        (τ → l(L)) needs the e^{−λ/√2} ≥ 1e-301 that double precision still holds (the limit of
        ``n``, :data:`MAX_ZEROS`, keeps every channel below it).
        """
        lam = np.arange(0.05, 2.0**level * (2.3 * n + 20.0), 0.05)
        real = lam[lam <= _LAM_REAL]
        rays = [ray_seeds(logf, d * self.p.omega0 * real**2) for d in (1.0, -1.0)]
        rays.append(ray_seeds(logf, 1j * self.p.omega0 * lam**2))
        return np.concatenate([np.zeros(1, dtype=complex)] + rays)

    def poles(self, n: int = 40) -> np.ndarray:
        """The n open-loop eigenvalues of smallest modulus: the rigid double 0, then ±iω_k ((F2)).

        Damped: the roots of the open loop's boundary determinant (eq. (P1d)), found and counted
        as :meth:`closed_loop_poles` does with the zero law.
        """
        n = check_count("n", n, 1)
        if self.p.damped:
            return self.closed_loop_poles(OpenLoop(), n)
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

    # --- closed loop -------------------------------------------------------------------------
    def characteristic(self, controller, theta_d: float = 0.5):
        """Log Δ(s) of the closed loop with ``controller`` (a Controller or a LinearizedLaw), vectorized."""
        law = _law(controller, self.p, theta_d)

        def logf(s):
            s = np.atleast_1d(np.asarray(s, dtype=complex))
            V, lf = basis_values(lam_of(self.p, s))
            return log_det(closed_loop_block(self.p, law, V, s), lf)

        return logf

    def count_poles(self, controller, radius: float, theta_d: float = 0.5) -> int:
        """Number of closed-loop eigenvalues with |s| < radius (argument principle, docs/model.md §6.3).

        ``radius`` [1/s] is at most 4e6 ω0 (|λ| = 2000, :data:`MAX_COUNT_LAMBDA`; about 1270
        eigenvalues inside): the circle is sampled at 64 |λ| points or more. ValueError if an
        eigenvalue lies on the circle.
        """
        r_max = MAX_COUNT_LAMBDA**2 * self.p.omega0
        radius = check_range("radius", radius, 0.0, r_max, lo_open=True)
        self._check_circle(radius)
        logf = self.characteristic(controller, theta_d)
        return winding_number(logf, radius, n_start=max(1024, int(64 * np.sqrt(radius / self.p.omega0))))

    def closed_loop_poles(self, controller, n: int = 20, theta_d: float = 0.5, delay: float = 0.0, box=None):
        """The n closed-loop eigenvalues of smallest modulus [1/s], complex, sorted by modulus; or,
        with ``box = (re_min, omega_max)``, every root in re_min < Re s, |Im s| < omega_max.

        ``delay`` h [s] delays both law outputs (τ, F): the loop's K(s) becomes e^{−sh}K(s)
        (eq. (P5)). With a delay a box is required (the delay adds root chains far to the left, so
        "the n smallest" is no useful set): its roots are counted by the argument principle on the
        rectangle up to a proven right bound on Re s (:mod:`flexmodal.pde.delayed`), rightmost
        first. Without a delay a box is answered from the counted circle of the n smallest
        (n doubled until the circle holds the box). ``delay=0`` without a box is the
        undelayed result, unchanged.

        Each member of a conjugate pair is counted. The law's hidden modes (those its linearization
        neither excites nor reads, :meth:`LinearizedLaw.minimal`) are eigenvalues exactly; the others
        solve Δ(s) = 0 for the minimal K(s), refined by Newton to ~1e-14 relative, and the argument
        principle confirms that no eigenvalue of smaller modulus is missing (RuntimeError otherwise).
        Weak laws are resolved alike: the rigid pair of a hub law with gains of 1e-300 comes out to
        2e-16 relative. ``n`` is at most 400 (:data:`MAX_POLES`, about 4 s).

        Raises
        ------
        ValueError
            If ``n`` is out of range, or a gain of the linearized law is below the smallest normal
            double (2.2e-308): the eigenvalues it moves off 0 are not representable then.
        """
        n = check_size(
            "n",
            n,
            MAX_POLES,
            1,
            "400 eigenvalues take about 4 s: the finite-element starting "
            "guess is a dense eigenproblem of 4n + 2 states, whose cost grows like n^3",
        )
        if not isinstance(controller, Controller):
            raise TypeError(f"controller must be a flexmodal.controllers.Controller, got {type(controller).__name__}")
        delay = check_range("delay", delay, 0.0, 1.0)
        if box is not None or delay:
            return box_poles(self, controller, theta_d, delay, check_box(box, delay), MAX_POLES)
        law, hidden = linearize(controller, self.p, theta_d).minimal()
        gains = np.abs(np.concatenate([m.ravel() for m in (law.A, law.B, law.C, law.D)]))
        sub = gains[(gains > 0) & (gains < np.finfo(float).tiny)]
        if sub.size:
            raise ValueError(
                f"the law {type(controller).__name__} has a gain of {float(sub[0]):.3g} in its linearization, below "
                f"the smallest normal double {np.finfo(float).tiny:.3g}: the closed-loop eigenvalues it moves off "
                "the rigid double root at 0 are not representable; use gains >= 1e-300"
            )
        logf = self.characteristic(law, theta_d)

        lin = law.as_controller()

        def guesses(level):  # the FE closed loop of the same (affine) K(s): a starting guess only
            g = sort_complex(_fe_guesses(self.p, min(2**level * max(16, n), MAX_ELEMENTS), lin, theta_d))
            if g.size == 0:  # no FE guess: the open loop's own eigenvalues (weak laws move them little)
                g = self.poles(n + 12)
            g = g[g.imag >= -1e-9 * np.abs(g)][: n + 12]
            # Newton stays on the real axis from a real guess: a real FE eigenvalue is also tried
            # off it (the rigid pair of a weak law is a complex pair below the FE's round-off,
            # which puts two real eigenvalues there); 0 catches a root at 0 exactly
            flat = g[np.abs(g.imag) <= np.abs(g.real)]
            # a cluster far below the PDE's scale (weak gains near the rigid double root) is below
            # the FE's resolution too: it is searched from a fan of seeds instead
            tiny = np.any((g != 0) & (np.abs(g) < 1e-6 * self.p.omega0))  # (an exact 0 is seeded as is)
            fan = fan_seeds(logf, 1e-6 * self.p.omega0) if tiny else np.zeros(0, dtype=complex)
            return np.concatenate([g, flat * np.exp(0.25j * np.pi), fan, [0.0]])

        return self._roots(logf, guesses, n, what="closed-loop eigenvalues", known=hidden)

    def delay_margin(self, controller, theta_d: float = 0.5, omega_max=None) -> DelayMargin:
        """The delay margin of ``controller`` on the PDE: the largest h such that every delay in
        [0, h) of both law outputs keeps every root in Re s < 0 (docs/spillover.md §10).

        0.0 with the mechanism stated when no delay is tolerated: the undamped beam's resonances on
        the imaginary axis, or a high-frequency chain (|μ(iω)| ≥ 1 for the loop's eigenvalues μ as
        ω → ∞). Otherwise the smallest destabilizing crossing |μ(iω)| = 1 of a scan that covers the
        resonances (damped open-loop roots) and runs to ``omega_max`` (default
        max(1e8, 1e5/c) rad/s, the asymptotic regime), where the trend of max |μ| over the top
        decade is reported. ValueError if the undelayed loop is not stable (a hidden mode of the
        law exactly at 0 excepted, as in ``analysis.delay_margin``).
        """
        if not isinstance(controller, Controller):
            raise TypeError(f"controller must be a flexmodal.controllers.Controller, got {type(controller).__name__}")
        if omega_max is not None:
            omega_max = check_range("omega_max", omega_max, 0.0, 1e14, lo_open=True)
        return pde_delay_margin(self, controller, theta_d, omega_max)

    def _roots(self, logf, guesses, n, what, known=()):
        """N roots of smallest modulus: Newton from guesses(level), level = 0, 1, 2 (each finer or
        wider), counted on a circle in a gap.

        ``known`` are roots of the product that are not zeros of logf (hidden modes), added as is.
        Only the upper half plane of the guesses is used (the roots come in conjugate pairs).
        """
        known = np.asarray(known, dtype=complex)
        last, pool = None, np.zeros(0, dtype=complex)
        for level in range(3):
            g = sort_complex(guesses(level))
            g = g[g.imag >= -1e-9 * np.abs(g)]
            new = newton_distinct(logf, g, known=pool)
            # every level's roots are kept; one of each conjugate pair (Newton may cross the real axis)
            pool = distinct(np.concatenate([pool, new.real + 1j * np.abs(new.imag)]))
            found = _closed_conj(with_multiplicity(logf, pool, conjugates=True))
            allr = np.concatenate([found, known])
            R = gap_radius(np.abs(allr), n)
            if R is None:
                continue
            self._check_circle(R, n)
            inside = int(np.sum(np.abs(found) < R))
            count = winding_number(logf, R, n_start=max(1024, int(64 * np.sqrt(R / self.p.omega0))))
            last = (count, inside, R)
            if count == inside:
                return allr[np.lexsort((-allr.imag, allr.real, np.abs(allr)))][:n]
        if last is None:
            raise RuntimeError(f"PDE {what}: fewer than {n + 1} distinct roots found from the guesses")
        raise RuntimeError(
            f"PDE {what}: the argument principle counts {last[0]} inside |s| < {last[2]:.6g}, Newton found {last[1]}"
        )

    def countable_poles(self, controller, n: int = 40, theta_d: float = 0.5) -> np.ndarray:
        """The n lowest closed-loop roots, or as many as can be counted: where the circle around 0
        would reach the Kelvin–Voigt point s = −1/c (or the count fails), n is halved, down to 4,
        and the last error is raised there (docs/model.md §6.6).
        """
        while True:
            try:
                return self.closed_loop_poles(controller, n, theta_d)
            except (ValueError, RuntimeError):
                if n <= 4:
                    raise
                n = max(4, n // 2)

    def _check_circle(self, radius: float, n=None) -> None:
        """ValueError if a counting circle would enclose the Kelvin–Voigt beam's accumulation point
        s = −1/c (infinitely many roots there: the argument principle does not apply).
        """
        c = self.p.kelvin_voigt
        if c and radius >= 0.5 / c:
            what = f"the {n} roots of smallest modulus reach" if n else f"the circle |s| = {radius:.4g} reaches"
            raise ValueError(
                f"{what} half-way to s = -1/c = {-1.0 / c:.4g} 1/s, where the Kelvin-Voigt beam's spectrum "
                f"accumulates (kelvin_voigt = {c:g} s): ask for fewer roots, or count in a box that keeps "
                "clear of it: closed_loop_poles(law, box=(re_min, omega_max)) with re_min > -1/c"
            )

    def high_frequency_damping(self, controller, theta_d: float = 0.5) -> float:
        r"""Lim Re(s) along the high-frequency branch [1/s] (docs/model.md §6.4).

        For large real λ the terms :math:`e^{-\lambda}` are dropped: Δ becomes
        :math:`A(\lambda)z + C(\lambda) + B(\lambda)/z` with :math:`z = e^{i\lambda}`, whose roots
        :math:`z(\lambda)` give the branch :math:`\lambda_k = 2\pi k - i\log z(\lambda_k)`, so
        :math:`\mathrm{Re}\,s = 2\omega_0\lambda\log|z(\lambda)| + O(\lambda^{-1})`. That is
        evaluated at λ = 1000, 2000, 4000, 8000 and extrapolated (Richardson, cubic in 1/λ); the
        least damped root family is returned, 0 when its limit is within 1e-6 ω0 of 0 (no uniform
        decay). The undamped beam's branch only (ValueError for a damped plant, whose upper
        spectrum is its own damping's: Re s → −∞ along the Kelvin–Voigt branch, docs/model.md §6.6).
        """
        check_undamped(self.p, "the high-frequency branch of docs/model.md §6.4")
        return branch_damping(self.p, _law(controller, self.p, theta_d))


def pde_model(p: Manipulator) -> PDEModel:
    """The PDE model (M1)-(M4) of ``p`` (docs/model.md §6)."""
    if not isinstance(p, Manipulator):
        raise TypeError(f"pde_model needs a Manipulator, got {type(p).__name__}")
    return PDEModel(p)
