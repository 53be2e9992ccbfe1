"""An independent high-precision (mpmath) reference for the damped, delayed flexible link.

A plain module imported by the tests (``tests/test_pde_damped.py``), written from the equations
of docs/model.md §3.1 and §6 and the laws of docs/controllers.md only, not from flexmodal's PDE
code, so that it can check that code.

The model (docs/model.md (M1d)–(M4d)), in the inertial deflection l(x, t), l(0, t) = 0,
θ = l_x(0, t), payload at x = L::

    ρ l_tt + μ l_t + EI (l_xxxx + c l_xxxxt) = 0            0 < x < L
    I_m θ_tt + B θ_t − EI (l_xx + c l_xxt)(0) = τ
    m l_tt(L) − EI (l_xxx + c l_xxxt)(L) = F
    (l_xx + c l_xxt)(L) = 0

With l = φ(x) e^{st}: φ'''' = b φ, b = β⁴ = −(ρ s² + μ s) / (EI (1 + c s)). The solution is
written in the Krylov ("Cauchy") basis of that ODE,

    K_k(x) = Σ_n b^n x^{4n+k} / (4n+k)!,    K_k^{(d)}(0) = δ_kd   (k, d = 0 … 3),

summed as power series in mpmath, so every entry of the boundary matrix is a polynomial in s
times an entire function of b: the determinant depends on no branch of β and is analytic in s
everywhere except at s = −1/c, the pole of b (the Kelvin–Voigt beam's accumulation point). With
φ = Σ a_k K_k and K_k' = K_{k−1} (K_0' = b K_3): φ(0) = a_0, φ'(0) = a_1, φ''(0) = a_2 and::

    φ(L)    = a0 K0   + a1 K1   + a2 K2   + a3 K3
    φ''(L)  = a0 b K2 + a1 b K3 + a2 K0   + a3 K1
    φ'''(L) = a0 b K1 + a1 b K2 + a2 b K3 + a3 K0

Measured signals (flexmodal's definitions, docs/model.md §5.5): ``theta`` = φ'(0), ``lL`` = φ(L),
``yL`` = φ(L) − L φ'(0), ``lxxx_L`` = (1 + cs) φ'''(L) (force/EI), ``lxx_0`` = (1 + cs) φ''(0),
each ``*_t`` rate s times its base.

Laws, linearized at rest (the deviation e = θ − θ_d is θ itself), both outputs delayed by h
(multiplied by E = e^{−sh}):

- JointPD(kp, kd): τ = −kp θ − kd θ_t, F = 0 (docs/controllers.md (C0));
- BoundaryPD(kp, kd, k, tip_rate_term): τ as JointPD,
  F = −k (l_t(L) − l_xxx(L)) + [m l_xxxt(L) if tip_rate_term] (docs/controllers.md (C1)).

The four boundary rows on (a0, a1, a2, a3), open loop (right-hand sides τ and F)::

    φ(0)                                               = 0
    (I_m s² + B s) φ'(0) − EI (1 + cs) φ''(0)          = τ
    φ''(L)                                             = 0   (not multiplied by 1 + cs)
    m s² φ(L) − EI (1 + cs) φ'''(L)                    = F

With a law substituted the hub row becomes (I_m s² + B s + E(kp + kd s)) φ'(0) − EI(1 + cs) φ''(0)
and the tip row (m s² + E k s) φ(L) − (1 + cs)(EI + E k + [E m s]) φ'''(L); :func:`char` is the
determinant of that 4×4 matrix. With ``hub="clamped"`` the hub row is φ'(0) = 0 instead.

Precision: ``DPS`` decimal digits plus about 0.9 |βL| more (the Krylov functions cancel like
e^{|βL|}); the results are mpmath numbers carrying that precision.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mpmath
from mpmath import mp

DPS = 50
"""Decimal digits of the reference (more are added for large |βL|)."""

COUNT_DPS = 25
"""Decimal digits used when sampling a contour for the argument principle (the phase only)."""


@dataclass(frozen=True)
class Plant:
    """The parameters as mpmath numbers (exactly the doubles of the ``Manipulator``)."""

    EI: mpmath.mpf
    rho: mpmath.mpf
    L: mpmath.mpf
    Im: mpmath.mpf
    m: mpmath.mpf
    c: mpmath.mpf
    mu: mpmath.mpf
    B: mpmath.mpf


@dataclass(frozen=True)
class Law:
    """A linear law: τ = −kp θ − kd θ_t, F = −k (l_t(L) − l_xxx(L)) + [m l_xxxt(L) if tip]."""

    kp: float = 0.0
    kd: float = 0.0
    k: float = 0.0
    tip_rate_term: bool = False


def plant(p) -> Plant:
    """The fields of a ``flexmodal.Manipulator`` (or of any object that has them) in mpmath."""
    if isinstance(p, Plant):
        return p
    return Plant(
        *(mpmath.mpf(float(getattr(p, name))) for name in ("EI", "rho", "L", "Im", "m")),
        mpmath.mpf(float(p.kelvin_voigt)),
        mpmath.mpf(float(p.viscous)),
        mpmath.mpf(float(p.hub_damping)),
    )


def law_gains(law) -> Law:
    """The gains of ``law``: None (open loop, τ = F = 0), a :class:`Law`, JointPD or BoundaryPD.

    A flexmodal controller is read by its attributes: ``kp``, ``kd`` (both laws), ``k`` and
    ``tip_rate_term`` (BoundaryPD only; a JointPD applies no tip force).
    """
    if law is None:
        return Law()
    if isinstance(law, Law):
        return law
    if not (hasattr(law, "kp") and hasattr(law, "kd")):
        raise TypeError(f"not a JointPD/BoundaryPD law: {law!r}")
    if hasattr(law, "k"):
        return Law(float(law.kp), float(law.kd), float(law.k), bool(law.tip_rate_term))
    return Law(float(law.kp), float(law.kd))


def _digits(pl: Plant, s: complex, base: int) -> int:
    """Working digits at s: ``base`` plus the cancellation of the Krylov series, ~|βL|/ln 10."""
    den = abs(1.0 + float(pl.c) * s)
    if den == 0.0:
        raise ValueError("s = -1/c is the Kelvin-Voigt beam's essential singularity")
    num = abs(float(pl.rho) * s * s + float(pl.mu) * s)
    beta_l = (num / (float(pl.EI) * den)) ** 0.25 * float(pl.L)
    return base + math.ceil(0.9 * beta_l) + 5


def beta4(pl: Plant, s):
    """The coefficient b = β⁴ = −(ρ s² + μ s) / (EI (1 + c s)) of φ'''' = b φ."""
    return -(pl.rho * s * s + pl.mu * s) / (pl.EI * (1 + pl.c * s))


SERIES_MAX = 4.0
"""|βx| up to which :func:`krylov` sums the series; past it the closed forms (no cancellation there)."""


def krylov_series(b, x) -> tuple:
    """(K_0, K_1, K_2, K_3)(x) of φ'''' = b φ as power series in b x⁴ (entire in b).

    Summed past the largest term (4n > |βx|) until a term falls below the working precision
    relative to the largest one (which bounds the cancellation error anyway).
    """
    z = b * x**4
    eps = mpmath.mpf(2) ** (-mp.prec - 8)
    peak = 2 * float(abs(z)) ** 0.25 + 4
    out = []
    for k in range(4):
        term = x**k / math.factorial(k)
        total = term
        biggest = abs(term)
        n = 0
        while True:
            j = 4 * n + k
            term = term * z / ((j + 1) * (j + 2) * (j + 3) * (j + 4))
            total += term
            n += 1
            a = abs(term)
            if a > biggest:
                biggest = a
            if 4 * n > peak and a <= eps * biggest:
                break
        out.append(total)
    return tuple(out)


def krylov_closed(b, x, branch: int = 0) -> tuple:
    """(K_0, K_1, K_2, K_3)(x) in closed form, β = i^branch b^{1/4} (any fourth root: the same result).

    K_0 = (cosh βx + cos βx)/2, K_1 = (sinh βx + sin βx)/(2β), K_2 = (cosh βx − cos βx)/(2β²),
    K_3 = (sinh βx − sin βx)/(2β³): invariant under β → iβ, hence functions of b = β⁴ alone.
    """
    beta = mpmath.root(b, 4) * mpmath.mpc(0, 1) ** branch
    ep = mpmath.exp(beta * x)
    eq = mpmath.exp(1j * beta * x)
    ch, sh = (ep + 1 / ep) / 2, (ep - 1 / ep) / 2
    co, si = (eq + 1 / eq) / 2, (eq - 1 / eq) / 2j
    return ((ch + co) / 2, (sh + si) / (2 * beta), (ch - co) / (2 * beta**2), (sh - si) / (2 * beta**3))


def krylov(b, x) -> tuple:
    """(K_0 … K_3)(x), K_k^{(d)}(0) = δ_kd: the series for |βx| ≤ SERIES_MAX, else the closed forms."""
    if float(abs(b)) ** 0.25 * float(abs(x)) <= SERIES_MAX:
        return krylov_series(b, x)
    return krylov_closed(b, x)


def _values(pl: Plant, s):
    """(b, φ(L), φ''(L), φ'''(L) rows) at s: each a list of 4 coefficients on (a0 … a3)."""
    b = beta4(pl, s)
    k0, k1, k2, k3 = krylov(b, pl.L)
    phi = [k0, k1, k2, k3]
    phi2 = [b * k2, b * k3, k0, k1]
    phi3 = [b * k1, b * k2, b * k3, k0]
    return b, phi, phi2, phi3


def boundary_matrix(p, law, s, h=0.0, hub: str = "free"):
    """The 4×4 boundary matrix (rows φ(0), hub, φ''(L), tip) with the delayed law substituted.

    Must be called inside an mpmath precision context (:func:`char` and :func:`transfer` do).
    """
    pl = plant(p)
    g = law_gains(law)
    s = mpmath.mpc(s)
    e = mpmath.exp(-s * mpmath.mpf(float(h))) if h else mpmath.mpf(1)
    kv = 1 + pl.c * s
    _, phi, phi2, phi3 = _values(pl, s)
    if hub == "free":
        hub_row = [0, pl.Im * s * s + pl.B * s + e * (g.kp + g.kd * s), -pl.EI * kv, 0]
    elif hub == "clamped":
        hub_row = [0, 1, 0, 0]
    else:
        raise ValueError(f"hub must be 'free' or 'clamped', not {hub!r}")
    tip_p = pl.m * s * s + e * g.k * s
    tip_q = kv * (pl.EI + e * g.k + (e * pl.m * s if g.tip_rate_term else 0))
    tip_row = [tip_p * u - tip_q * v for u, v in zip(phi, phi3, strict=True)]
    return mpmath.matrix([[1, 0, 0, 0], hub_row, phi2, tip_row])


def char(p, law, s, h=0.0, hub: str = "free", dps: int = DPS):
    """The closed-loop characteristic function Δ(s): det of :func:`boundary_matrix` (mpmath complex).

    Analytic in s except at s = −1/c; with ``law=None`` the open loop (τ = F = 0). ``h`` delays
    both law outputs (factor e^{−sh}).
    """
    pl = plant(p)
    with mp.workdps(_digits(pl, complex(s), dps)):
        m = boundary_matrix(pl, law, s, h, hub)
        # the first row is (1, 0, 0, 0): the determinant is that of the lower right 3×3 block
        return (
            m[1, 1] * (m[2, 2] * m[3, 3] - m[2, 3] * m[3, 2])
            - m[1, 2] * (m[2, 1] * m[3, 3] - m[2, 3] * m[3, 1])
            + m[1, 3] * (m[2, 1] * m[3, 2] - m[2, 2] * m[3, 1])
        )


def newton_root(p, law, s0, h=0.0, tol=1e-30, hub: str = "free", maxiter: int = 60):
    """A root of :func:`char` by Newton's method from ``s0`` (mpmath complex).

    The derivative is a central difference of step |s|·10^(−DPS/2), accurate far beyond ``tol``;
    iterates until the step is at most ``tol``·|s|. RuntimeError if it does not converge.
    """
    pl = plant(p)
    s = mpmath.mpc(s0)
    with mp.workdps(DPS + 10):
        for _ in range(maxiter):
            scale = max(abs(s), mpmath.mpf(1e-300))
            d = scale * mpmath.mpf(10) ** (-(DPS // 2))
            f0 = char(pl, law, s, h, hub)
            df = (char(pl, law, s + d, h, hub) - char(pl, law, s - d, h, hub)) / (2 * d)
            if f0 == 0:
                return s
            step = f0 / df
            s = s - step
            if abs(step) <= tol * max(abs(s), mpmath.mpf(1e-300)):
                return +s
    raise RuntimeError(f"Newton from {s0} did not converge (last {s}, step {step})")


def transfer(p, s, inputs=("tau", "F"), outputs=("theta", "lL")):
    """The open-loop transfer matrix H(s) (len(outputs) × len(inputs), nested lists of mpc).

    Solves the 4×4 boundary system with a unit right-hand side on the hub row (``tau``, ``p1``)
    or the tip row (``F``, ``p2``) and reads the outputs from the coefficients.
    """
    pl = plant(p)
    rows = {"tau": 1, "p1": 1, "F": 3, "p2": 3}
    with mp.workdps(_digits(pl, complex(s), DPS)):
        s = mpmath.mpc(s)
        a_mat = boundary_matrix(pl, None, s)
        _, phi, phi2, phi3 = _values(pl, s)
        kv = 1 + pl.c * s
        out: list[list] = [[] for _ in outputs]
        for name in inputs:
            rhs = mpmath.matrix(4, 1)
            rhs[rows[name]] = 1
            a = mpmath.lu_solve(a_mat, rhs)
            phil = sum(u * a[i] for i, u in enumerate(phi))
            phi3l = sum(u * a[i] for i, u in enumerate(phi3))
            base = {
                "theta": a[1],
                "lL": phil,
                "yL": phil - pl.L * a[1],
                "lxxx_L": kv * phi3l,
                "lxx_0": kv * a[2],
                "phi2_L": sum(u * a[i] for i, u in enumerate(phi2)),  # the moment row: 0
            }
            for i, o in enumerate(outputs):
                if o.endswith("_t"):
                    out[i].append(s * base[o[:-2]])
                else:
                    out[i].append(base[o])
        return out


def winding(f, z_of_t, n0: int = 64, max_step: float = 0.5, max_depth: int = 40) -> int:
    """Winding number of f(z(t)) about 0 along the closed path z(t), t ∈ [0, 1].

    ``n0`` uniform samples, each interval bisected until f's phase changes by at most
    ``max_step`` rad across it (so no turn of 2π between samples goes unseen). RuntimeError when
    the bisection does not resolve a phase jump (a root on the path), or the total is not an
    integer multiple of 2π.
    """
    ts = [mpmath.mpf(i) / n0 for i in range(n0 + 1)]
    vals = [f(z_of_t(t)) for t in ts[:-1]]
    vals.append(vals[0])
    total = 0.0
    for i in range(n0):
        stack = [(ts[i], ts[i + 1], vals[i], vals[i + 1], 0)]
        while stack:
            t0, t1, f0, f1, depth = stack.pop()
            d = float(mpmath.arg(f1 / f0))
            if abs(d) <= max_step:
                total += d
                continue
            if depth >= max_depth:
                raise RuntimeError(f"phase not resolved near z = {complex(z_of_t(t0))}: a root on the path?")
            tm = (t0 + t1) / 2
            fm = f(z_of_t(tm))
            # left half is summed first (stack: push the right one first)
            stack.append((tm, t1, fm, f1, depth + 1))
            stack.append((t0, tm, f0, fm, depth + 1))
    turns = total / (2 * math.pi)
    n = round(turns)
    if abs(turns - n) > 1e-6:
        raise RuntimeError(f"winding number {turns} is not an integer")
    return n


def count_circle(p, law, radius, h=0.0, n0: int = 128, dps: int = COUNT_DPS) -> int:
    """Number of roots of :func:`char` with |s| < radius (argument principle)."""
    pl = plant(p)
    r = mpmath.mpf(float(radius))
    return winding(lambda z: char(pl, law, z, h, dps=dps), lambda t: r * mpmath.expjpi(2 * t), n0)


def count_rectangle(p, law, re_min, re_max, im_max, h=0.0, n0: int = 256, dps: int = COUNT_DPS) -> int:
    """Number of roots of :func:`char` with re_min < Re s < re_max and |Im s| < im_max."""
    pl = plant(p)
    corners = [
        mpmath.mpc(re_min, -im_max),
        mpmath.mpc(re_max, -im_max),
        mpmath.mpc(re_max, im_max),
        mpmath.mpc(re_min, im_max),
    ]
    lengths = [abs(corners[(i + 1) % 4] - corners[i]) for i in range(4)]
    total = sum(lengths)
    cum = [mpmath.mpf(0)]
    for length in lengths:
        cum.append(cum[-1] + length / total)

    def z_of_t(t):
        for i in range(4):
            if t <= cum[i + 1] or i == 3:
                u = (t - cum[i]) / (cum[i + 1] - cum[i])
                return corners[i] + u * (corners[(i + 1) % 4] - corners[i])
        raise AssertionError

    return winding(lambda z: char(pl, law, z, h, dps=dps), z_of_t, n0)


def undamped_frequencies(p, n: int, hub: str = "free", step: float = 0.05) -> list:
    """The n lowest nonzero natural frequencies ω_k [rad/s] of the undamped open loop (mpf).

    Independent of flexmodal's root finders: on s = iω every entry of the boundary matrix is real
    (b = ρω²/EI > 0), so Δ(iω) is real; its sign changes on a grid of spacing ``step`` in
    λ = βL = (ρω²/EI)^{1/4} L bracket the roots, each refined by :func:`newton_root`. The rigid
    root ω = 0 of the free hub is skipped (the grid starts at λ = step).
    """
    pl = plant(p)
    if pl.c or pl.mu or pl.B:
        raise ValueError("undamped_frequencies: the plant is damped")
    scale = math.sqrt(float(pl.EI) / float(pl.rho)) / float(pl.L) ** 2  # ω = λ² scale

    def value(lam: float) -> float:
        d = char(pl, None, 1j * lam * lam * scale, hub=hub, dps=COUNT_DPS)
        return float(d.real)

    out: list = []
    lam0, f0 = step, value(step)
    while len(out) < n:
        lam1 = lam0 + step
        f1 = value(lam1)
        if f0 == 0.0 or (f0 < 0.0) != (f1 < 0.0):
            guess = 0.5 * (lam0 + lam1)
            root = newton_root(pl, None, 1j * guess * guess * scale, hub=hub)
            with mp.workdps(DPS):
                out.append(abs(root.imag))
        lam0, f0 = lam1, f1
    return out


def kelvin_voigt_roots(omega, c) -> tuple:
    """The two roots of s² + c ω² s + ω² = 0 (a Kelvin–Voigt mode of undamped frequency ω)."""
    with mp.workdps(DPS):
        omega = mpmath.mpf(omega)
        c = mpmath.mpf(c)
        half = c * omega**2 / 2
        disc = mpmath.sqrt(mpmath.mpc(half**2 - omega**2))
        return (-half + disc, -half - disc)
