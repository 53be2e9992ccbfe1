"""The damped (and delayed) PDE model against an independent mpmath reference (tests/pde_reference.py).

The reference is the 4×4 boundary determinant of docs/model.md (M1d)–(M4d) in the Krylov basis,
written from the equations alone (its module docstring), at 50+ digits. It is checked first by
itself (undamped frequencies, the exact Kelvin–Voigt ratio, a rigid limit of the delayed loop, an
FE delay margin), then ``flexmodal.pde_model`` is checked against it: closed-loop poles (each
refined by the reference's Newton, and counted by its argument principle), damping ratios,
frequency responses and the delayed closed-loop poles in a box.
"""

from __future__ import annotations

import mpmath
import numpy as np
import pde_reference as ref
import pytest
import scipy.linalg as sla

import flexmodal as fm
from flexmodal.analysis import delay_margin
from flexmodal.controllers import BoundaryPD, JointPD
from flexmodal.engine.closed_loop import ClosedLoop

PAPER = fm.PAPER

CASES = {
    "kelvin_voigt": {"kelvin_voigt": 1e-4},
    "viscous": {"viscous": 0.05},
    "hub_damping": {"hub_damping": 0.02},
    "all_three": {"kelvin_voigt": 2e-4, "viscous": 0.02, "hub_damping": 0.01},
}
LAWS = {
    "BoundaryPD": BoundaryPD,
    "BoundaryPD_no_tip_rate": lambda: BoundaryPD(tip_rate_term=False),
    "JointPD": JointPD,
}
RTOL = 1e-9  # flexmodal's root against the reference's refinement of it


def _rel(a, b) -> float:
    return float(abs(mpmath.mpc(a) - mpmath.mpc(b)) / abs(mpmath.mpc(b)))


def _refine_all(p, law, roots, h=0.0):
    """Each root refined by the reference's Newton; the worst relative move."""
    refined = [ref.newton_root(p, law, complex(r), h=h) for r in roots]
    worst = max(_rel(r, q) for r, q in zip(roots, refined, strict=True))
    return refined, worst


def _assert_distinct(refined, rtol=1e-7):
    for i, a in enumerate(refined):
        for b in refined[:i]:
            assert abs(a - b) > rtol * abs(a), f"root {complex(a)} listed twice"


# -- the reference by itself ------------------------------------------------------------------


@pytest.mark.parametrize("hub", ["free", "clamped"])
def test_reference_undamped_open_loop_is_the_exact_frequencies(hub):
    # its own sign-change scan of Δ(iω), refined at 50 digits, against (F1)/(F2) in double
    mine = ref.undamped_frequencies(PAPER, 6, hub)
    exact = fm.exact_frequencies(PAPER, 6, hub=hub)
    for w_ref, w in zip(mine, exact, strict=True):
        assert _rel(w, w_ref) <= 1e-12
        # and ±iω is a root of the determinant (the residual after one more Newton is tiny)
        root = ref.newton_root(PAPER, None, 1j * float(w_ref), hub=hub)
        assert abs(root.real) <= 1e-30 * abs(root)
        assert _rel(root.imag, w_ref) <= 1e-30


def test_reference_series_and_closed_forms_agree():
    # the Krylov functions by series (|βL| <= 4 in use) and by cosh/cos (past it) are one function
    pl = ref.plant(PAPER.with_(kelvin_voigt=1e-4, viscous=0.05))
    with mpmath.mp.workdps(60):
        for s in (0.5j, 3 + 10j, 30j, -40 + 25j, 100 + 100j, 1000j):
            b = ref.beta4(pl, mpmath.mpc(s))
            a = ref.krylov_series(b, pl.L)
            for branch in range(4):  # no branch dependence: entire in b = β⁴
                c = ref.krylov_closed(b, pl.L, branch)
                assert max(float(abs(x - y) / abs(x)) for x, y in zip(a, c, strict=True)) < 1e-45


def test_reference_winding_counts_known_roots():
    # the contour counter on a function with known roots: 3 inside |z| < 2, 3 in the rectangle
    def f(z):
        return (z - 1) * (z + 1.5j) * (z - 0.3 - 0.2j) * (z - 5) * mpmath.exp(z)

    assert ref.winding(f, lambda t: 2 * mpmath.expjpi(2 * t)) == 3
    corners = [mpmath.mpc(0, -1), mpmath.mpc(6, -1), mpmath.mpc(6, 1), mpmath.mpc(0, 1)]

    def square(t):
        i = min(int(t * 4), 3)
        return corners[i] + (t * 4 - i) * (corners[(i + 1) % 4] - corners[i])

    assert ref.winding(f, square) == 3  # 1, 0.3 + 0.2j and 5


@pytest.mark.parametrize("c", [1e-4, 3e-3])
def test_reference_kelvin_voigt_modes_are_exactly_stiffness_proportional(c):
    # Kelvin–Voigt alone, open loop, hub free: s²/(1 + cs) = −ω_k², i.e. s² + cω_k² s + ω_k² = 0
    omegas = ref.undamped_frequencies(PAPER, 4)
    p = PAPER.with_(kelvin_voigt=c)
    for w in omegas:
        expected = ref.kelvin_voigt_roots(w, c)[0]
        root = ref.newton_root(p, None, complex(expected) * (1 + 1e-6))
        assert _rel(root, expected) <= 1e-20
        with mpmath.mp.workdps(ref.DPS):
            zeta = -root.real / abs(root)
            assert abs(zeta / (mpmath.mpf(c) * w / 2) - 1) <= 1e-20


@pytest.mark.parametrize("h", [0.0, 0.01, 0.05])
def test_reference_rigid_limit_of_the_delayed_joint_loop(h):
    # EI → ∞: the link turns rigidly, J s² + (B + μL³/3) s + e^{−sh}(kp + kd s) = 0 (a
    # quasi-polynomial solved directly); the elastic correction is O((s/ω_1)²) ~ 1e-15 at EI = 1e16
    p = PAPER.with_(EI=1e16, viscous=0.05, hub_damping=0.02)
    law = JointPD()
    with mpmath.mp.workdps(40):
        j = mpmath.mpf(p.Im) + mpmath.mpf(p.rho) * mpmath.mpf(p.L) ** 3 / 3 + mpmath.mpf(p.m) * mpmath.mpf(p.L) ** 2
        damp = mpmath.mpf(p.hub_damping) + mpmath.mpf(p.viscous) * mpmath.mpf(p.L) ** 3 / 3

        def rigid(s):
            return j * s * s + damp * s + mpmath.exp(-s * h) * (law.kp + law.kd * s)

        for guess in (-2.0 + 0.5j, -60.0 + 1.0j):
            expected = mpmath.findroot(rigid, mpmath.mpc(guess))
            root = ref.newton_root(p, law, complex(expected) * (1 + 1e-4), h=h)
            assert _rel(root, expected) <= 1e-9, (guess, complex(root), complex(expected))


def test_reference_delay_crossings_match_a_finite_element_delay_margin():
    # analysis.delay_margin on fem:10 and fem:20 (an ODE computation: no PDE code) gives the
    # (ω, h) at which BoundaryPD without the m·l_xxxt term has a root on the imaginary axis; the
    # reference, delayed by that h, has its root there to the FE error, which falls at 4th order
    law = BoundaryPD(tip_rate_term=False)
    errors = {}
    for n in (10, 20):
        margin = delay_margin(fm.fem_model(PAPER, n), law, omega_max=800.0)
        errors[n] = []
        for cross in margin.crossings:
            if cross.destabilizing and cross.omega < 800.0:
                root = ref.newton_root(PAPER, law, 1j * cross.omega, h=cross.delay)
                errors[n].append(float(abs(root - 1j * cross.omega)) / cross.omega)
    assert len(errors[20]) == len(errors[10]) >= 3  # 214, 301, 421, 702 rad/s
    assert max(errors[20]) <= 2e-4  # 1.3e-5 … 1.4e-4 (fem:40: 8e-7 … 9e-6)
    for e10, e20 in zip(errors[10], errors[20], strict=True):
        assert e20 < e10 / 8  # converging towards the reference (16 for 4th order)


# -- flexmodal's PDE model against the reference ----------------------------------------------


@pytest.mark.parametrize("law_name", list(LAWS))
@pytest.mark.parametrize("case", list(CASES))
def test_damped_closed_loop_poles_match_the_reference(case, law_name):
    p = PAPER.with_(**CASES[case])
    law = LAWS[law_name]()
    roots = fm.pde_model(p).closed_loop_poles(law, n=12)
    assert len(roots) == 12
    refined, worst = _refine_all(p, law, roots)
    assert worst <= RTOL, f"{case}/{law_name}: worst relative distance {worst:.2e}"
    _assert_distinct(refined)
    # closed under conjugation (each member of a pair listed), but for a pair cut by n = 12
    top = max(abs(r) for r in refined)
    for r in refined:
        if abs(r.imag) > 1e-12 * abs(r) and abs(r) < top * (1 - 1e-9):
            assert min(abs(mpmath.conj(r) - q) for q in refined) <= 1e-12 * abs(r)


@pytest.mark.parametrize(("case", "law_name"), [("all_three", "JointPD"), ("kelvin_voigt", "BoundaryPD_no_tip_rate")])
def test_damped_closed_loop_poles_are_the_lowest_by_the_argument_principle(case, law_name):
    # the reference's own count inside |s| < R, R between flexmodal's 12th and 13th modulus
    p = PAPER.with_(**CASES[case])
    law = LAWS[law_name]()
    roots = fm.pde_model(p).closed_loop_poles(law, n=13)
    r12, r13 = abs(roots[11]), abs(roots[12])
    assert r13 > 1.05 * r12  # (these cases have a gap there; BoundaryPD has a pair at the 12th/13th)
    radius = 0.5 * (r12 + r13)
    refined, _ = _refine_all(p, law, roots[:12])
    assert all(abs(r) < radius for r in refined)
    assert ref.count_circle(p, law, radius) == 12


def test_damping_ratios_and_frequencies_of_the_kelvin_voigt_beam():
    c = 1e-4
    pde = fm.pde_model(PAPER.with_(kelvin_voigt=c))
    omegas = ref.undamped_frequencies(PAPER, 4)
    zeta = pde.damping_ratios(4)
    for z, w in zip(zeta, omegas, strict=True):
        assert abs(z / float(c * w / 2) - 1) <= 1e-10
    for w_pde, w in zip(pde.natural_frequencies(4), omegas, strict=True):
        assert _rel(w_pde, w) <= 1e-12


@pytest.mark.parametrize("law_name", list(LAWS))
def test_undamped_plant_is_unchanged(law_name):
    law = LAWS[law_name]()
    damped = PAPER.with_(**CASES["all_three"])
    base = fm.pde_model(PAPER).closed_loop_poles(law, n=12)
    assert np.array_equal(base, fm.pde_model(PAPER.undamped()).closed_loop_poles(law, n=12))
    assert np.array_equal(base, fm.pde_model(damped.undamped()).closed_loop_poles(law, n=12))
    _, worst = _refine_all(PAPER, law, base)
    assert worst <= RTOL


def test_damped_frequency_response_matches_the_reference():
    p = PAPER.with_(**CASES["all_three"])
    omega = np.array([3.0, 47.0, 850.0])
    outputs = ["theta", "lL", "lxxx_L", "lxx_0"]
    h = fm.pde_model(p).frequency_response(omega, inputs=["tau", "F"], outputs=outputs)
    assert h.shape == (len(outputs), 2, len(omega))
    for k, w in enumerate(omega):
        expected = ref.transfer(p, 1j * w, inputs=("tau", "F"), outputs=outputs)
        # the asked channels τ → θ and F → l(L), and the shear/moment that the boundary laws read
        for i, o in enumerate(outputs):
            for j, name in enumerate(("tau", "F")):
                assert _rel(h[i, j, k], expected[i][j]) <= 1e-10, (w, name, o)
        # the reference's own reciprocity (θ/F = l(L)/τ): a check of its solve
        assert _rel(expected[0][1], expected[1][0]) <= 1e-30


# -- the delayed PDE model -----------


BOX = (-400.0, 3000.0)  # (re_min, omega_max): re_min < Re s, |Im s| < omega_max
RE_MAX = 1000.0  # the counting rectangle's right edge: every root of these loops has Re s < 40


@pytest.mark.parametrize("c", [0.0, 1e-4])
@pytest.mark.parametrize("h", [1e-4, 1e-3])
def test_delayed_closed_loop_poles_in_a_box(h, c):
    p = PAPER.with_(kelvin_voigt=c)
    law = BoundaryPD(tip_rate_term=False)
    roots = np.asarray(fm.pde_model(p).closed_loop_poles(law, delay=h, box=BOX))
    assert roots.size > 0
    refined, worst = _refine_all(p, law, roots, h=h)
    assert worst <= RTOL, f"h={h}, c={c}: worst relative distance {worst:.2e}"
    _assert_distinct(refined)
    for r in refined:
        assert BOX[0] < r.real < RE_MAX and abs(r.imag) < BOX[1], complex(r)
    # none missing: the reference's argument principle on the box (its right edge past all roots)
    count = ref.count_rectangle(p, law, BOX[0], RE_MAX, BOX[1], h=h)
    assert count == len(refined), f"h={h}, c={c}: the reference counts {count}, flexmodal returned {len(refined)}"


def test_reference_delayed_box_count_does_not_depend_on_the_right_edge():
    # the reference's own rectangle count: every root of these loops lies left of Re s = 100
    law = BoundaryPD(tip_rate_term=False)
    assert ref.count_rectangle(PAPER, law, BOX[0], 100.0, BOX[1], h=1e-3) == ref.count_rectangle(
        PAPER, law, BOX[0], RE_MAX, BOX[1], h=1e-3
    )


# -- a second discretization: the finite-element closed loop --------------------------------------


def _fe_eigenvalue_near(J, z):
    """The FE loop's eigenvalue nearest z, by inverse iteration (a dense eig of a Kelvin-Voigt FE loop
    loses the slow real eigenvalues: its stiffness c K has entries up to 1e14).
    """
    shift = z * (1 + 1e-6)
    lu = sla.lu_factor(J - shift * np.eye(len(J)))
    x = np.ones(len(J), dtype=complex)
    for _ in range(12):
        x = sla.lu_solve(lu, x)
        x /= np.linalg.norm(x)
    return shift + (x.conj() @ x) / (x.conj() @ sla.lu_solve(lu, x))


def _fe_errors(p, law, roots, n_elements):
    J = ClosedLoop(fm.fem_model(p, n_elements), law, 0.5).affine()[0]
    return np.array([abs(_fe_eigenvalue_near(J, z) - z) / abs(z) for z in roots])


@pytest.mark.parametrize("case", ["kelvin_voigt", "all_three"])
@pytest.mark.parametrize("law_name", ["BoundaryPD_no_tip_rate", "JointPD"])
def test_damped_pde_against_fem80(case, law_name):
    """The 12 lowest damped closed-loop roots against fem:80 to 1e-6 (its discretization error)."""
    p, law = PAPER.with_(**CASES[case]), LAWS[law_name]()
    roots = fm.pde_model(p).closed_loop_poles(law, n=12)
    assert _fe_errors(p, law, roots, 80).max() <= 1e-6


def test_damped_pde_with_the_tip_rate_term_against_fe_refinement():
    """With m l_xxxt(L) the folded FE loop's matrix has entries ~1e14 at N = 80 (c K times the fold),
    so its slow real roots carry round-off that grows with N (4.6e-4 at N = 80, 1.9e-9 at N = 10) while
    the upper ones converge at 4th order: each PDE root agrees with the best-resolved grid.
    """
    p, law = PAPER.with_(kelvin_voigt=1e-4), BoundaryPD()
    roots = fm.pde_model(p).closed_loop_poles(law, n=12)
    errs = np.array([_fe_errors(p, law, roots, n) for n in (10, 20, 40, 80)])
    assert errs.min(axis=0).max() <= 5e-6
    assert errs[-1, 6:].max() <= 2e-6  # the upper roots: fem:80 is the best grid
    assert errs[0, :2].max() <= 1e-7  # the slow real roots: fem:10, before round-off takes over
