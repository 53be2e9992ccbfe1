"""The PDE model (docs/model.md §6): exact transfer functions, zeros, closed-loop spectra, root counts.

References are independent of the scaled-basis solver: the characteristic equations (F1)/(F2),
the closed form tan y = -tanh y, finite-element closed loops extrapolated, and a hand-written
determinant in the unscaled Krylov basis evaluated in extended precision.
"""

import numpy as np
import pytest

import flexmodal as fm
from flexmodal.analysis import closed_loop_poles, exact_tip_zeros, frequency_response, poles_zeros
from flexmodal.controllers import RBFNN, AdaptiveBoundary, BoundaryPD, BoundaryPDRBF, JointPD
from flexmodal.controllers.linear import LinearizedLaw, linearize
from flexmodal.controllers.observer import design_lqg
from flexmodal.lti import abcd, transmission_zeros
from flexmodal.pde.roots import newton
from flexmodal.specs import build_model, parse_spec

P = fm.PAPER
PDE = fm.pde_model(P)
ZERO_LAW = LinearizedLaw((), np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((2, 0)), np.zeros((2, 0)))


def _match(ref, got):
    """For each reference value, the nearest computed one."""
    got = np.asarray(got)
    return np.array([got[np.argmin(np.abs(got - z))] for z in ref])


# --- open loop ----------------------------------------------------------------------------------
def test_open_loop_roots_are_the_exact_frequencies():
    w = fm.exact_frequencies(P, 10)
    r, ok = newton(PDE.characteristic(ZERO_LAW), 1j * w * (1 + 1e-3))
    assert ok.all()
    np.testing.assert_allclose(r.imag, w, rtol=1e-12)
    assert np.all(np.abs(r.real) < 1e-9 * w)
    np.testing.assert_allclose(PDE.natural_frequencies(4, hub="clamped"), fm.exact_frequencies(P, 4, "clamped"))


def test_krylov_and_exponential_bases_give_one_function():
    lf = PDE.characteristic(BoundaryPD())
    lam = 2.0 * np.exp(1j * np.linspace(0.1, 6.2, 9))  # the switch |lambda| = 2
    s = 1j * P.omega0 * lam**2
    d = lf(s * (1 - 1e-12)) - lf(s * (1 + 1e-12))
    assert np.all(np.abs(np.exp(d) - 1) < 1e-9)


def test_tip_zeros_closed_form_and_pde():
    z = exact_tip_zeros(P, 60)
    y = np.sqrt(z / (2 * P.omega0))
    assert np.all(np.abs(np.tan(y) + np.tanh(y)) < 1e-9 * (1 + np.tan(y) ** 2))
    assert np.all(np.diff(z) > 0)
    np.testing.assert_allclose(z[:4], [42.2815, 228.486, 564.217, 1049.16], rtol=5e-6)
    # the PDE's own zeros of tau -> lL (boundary-row determinant): real pairs at +-z
    zp = PDE.transmission_zeros("tau", "lL", 12)
    np.testing.assert_allclose(np.sort(np.abs(zp.real))[::2], z[:6], rtol=1e-10)
    assert np.all(np.abs(zp.imag) < 1e-9 * np.abs(zp))
    # collocated tau -> theta: the zeros are the clamped-hub frequencies
    _, zc = poles_zeros(PDE, "tau", "theta")
    np.testing.assert_allclose(np.abs(zc[:6:2]), fm.exact_frequencies(P, 3, "clamped"), rtol=1e-11)


def _tip_family(n_zero_at_0):
    z = exact_tip_zeros(P, 20)
    return np.concatenate([np.zeros(n_zero_at_0), z, -z]).astype(complex)


def _freq_family(p, n_zero_at_0, hub="free"):
    w = fm.exact_frequencies(p, 20, hub)
    return np.concatenate([np.zeros(n_zero_at_0), 1j * w, -1j * w])


# The 40 zeros of each channel against closed forms and limit cases, independent of the rows:
# tan y = -tanh y (l(L) = 0 and, with F = 0, l_xxx(L) = 0 on the zero dynamics), the clamped hub
# (theta = 0), a pinned tip (l(L) = 0: m -> inf), a moment-free pinned hub (l_xx(0) = 0: Im -> 0),
# a free tip (l_xxx(L) = 0: m -> 0); the rigid rotation is a double zero at 0 of l_xx(0), l_xxx(L).
ZERO_REFERENCES = {
    ("tau", "lL"): lambda: _tip_family(0),
    ("F", "theta"): lambda: _tip_family(0),  # reciprocity
    ("tau", "lxxx_L"): lambda: _tip_family(2),
    ("F", "lxx_0"): lambda: _tip_family(2),
    ("tau", "theta"): lambda: _freq_family(P, 0, "clamped"),
    ("F", "lL"): lambda: _freq_family(P.with_(m=P.m * 1e12), 0),
    ("tau", "lxx_0"): lambda: _freq_family(P.with_(Im=P.Im * 1e-16), 2),
    ("F", "lxxx_L"): lambda: _freq_family(P.with_(m=P.m * 1e-16), 2),
}


@pytest.mark.parametrize("channel", sorted(ZERO_REFERENCES))
def test_forty_zeros_of_every_channel(channel):
    ref = ZERO_REFERENCES[channel]()
    ref = ref[np.lexsort((-ref.imag, ref.real, np.abs(ref)))]
    n = 40 + int(np.sum(ref == 0))  # the 20 pairs of the family and the zeros at 0
    z = PDE.transmission_zeros(*channel, n)  # raises unless the argument principle counts n
    assert z.size == n
    np.testing.assert_allclose(_match(ref, z), ref, rtol=1e-9, atol=1e-12)  # every reference found
    np.testing.assert_allclose(_match(z, ref), z, rtol=1e-9, atol=1e-12)  # and nothing else


@pytest.mark.parametrize("inp", ["tau", "F"])
def test_zeros_of_the_tip_position_against_fem(inp):
    """y(L) = l(L) - L theta has no closed form: fem:40 at the lowest zeros, and 40 counted."""
    z = PDE.transmission_zeros(inp, "yL", 42)
    assert np.sum(np.abs(z) < 1e-12) == 2 and np.all(np.abs(z.real) < 1e-9 * np.abs(z).max())
    A, B, C, D = abcd(fm.fem_model(P, 40), [inp], ["yL"])
    zf = transmission_zeros(A, B, C, D)
    zf = zf[np.isfinite(zf) & (np.abs(zf) > 1e-3)]
    zf = zf[np.argsort(np.abs(zf))][:8]
    np.testing.assert_allclose(_match(zf, z), zf, rtol=2e-5)
    # the first zeros and those at 0 come out alone too (n = 1, 3: a circle inside the first gap)
    np.testing.assert_array_equal(PDE.transmission_zeros(inp, "yL", 1), [0.0])
    np.testing.assert_allclose(np.abs(PDE.transmission_zeros(inp, "yL", 3)), np.abs(z[:3]), rtol=1e-12)


def _krylov_H(s, out, p=P, inp="tau"):
    """Inp -> out by hand in the unscaled Krylov basis (docs/model.md eq. (P1)), extended precision.

    The unknowns are the derivatives 1, 2, 3 of phi at 0 (phi(0) = 0): theta is one of them, not a
    sum of basis values, whatever the hub's inertia.
    """
    s = np.clongdouble(s)
    EI, rho, L, Im, m = (np.longdouble(v) for v in (p.EI, p.rho, p.L, p.Im, p.m))
    b4 = -rho * s**2 / EI
    b = b4 ** np.longdouble(0.25)
    ch, sh, c, sn = np.cosh(b * L), np.sinh(b * L), np.cos(b * L), np.sin(b * L)
    K = [(ch + c) / 2, (sh + sn) / (2 * b), (ch - c) / (2 * b**2), (sh - sn) / (2 * b**3)]  # K_k(L)

    def d(k, j):  # d^j/dx^j K_k at L
        return K[k - j] if k >= j else b4 * K[k - j + 4]

    # unknowns phi'(0), phi''(0), phi'''(0) (phi(0) = 0)
    A = np.array(
        [
            [Im * s**2, -EI, 0],
            [d(1, 2), d(2, 2), d(3, 2)],
            [m * s**2 * d(1, 0) - EI * d(1, 3), m * s**2 * d(2, 0) - EI * d(2, 3), m * s**2 * d(3, 0) - EI * d(3, 3)],
        ],
        dtype=np.clongdouble,
    )
    rhs = np.array([1, 0, 0] if inp == "tau" else [0, 0, 1], dtype=complex)
    a = np.linalg.solve(A.astype(complex), rhs)
    if out == "theta":
        return a[0]
    return a[0] * complex(d(1, 0)) + a[1] * complex(d(2, 0)) + a[2] * complex(d(3, 0))


def test_frequency_response_against_fem_and_a_hand_solution():
    w = np.logspace(0, 1.6, 25)  # 1 ... 40 rad/s
    names = [n for n in PDE.output_names if n != "lxxx_L_t"]
    H = frequency_response(PDE, w, ["tau", "F"], names)
    # measured: fem:40 1.0e-6 / 8.3e-7 (lxx_0, discretization), fem:80 2.7e-7 / 1.4e-6, fem:160
    # 2.0e-6 / 8.7e-6 on two machines (Intel, AMD) -- the FE side's round-off grows with refinement
    # and with the LAPACK build; the hand solution below checks the PDE to 1e-9
    for n_el, tol in ((40, 3e-6), (80, 4e-6), (160, 3e-5)):
        Hf = frequency_response(fm.fem_model(P, n_el), w, ["tau", "F"], names)
        rel = np.abs(H - Hf) / np.abs(H).max(axis=2, keepdims=True)  # channel-wise (zeros inside)
        assert rel.max() < tol, (n_el, rel.max())
    wk = np.array([3.0, 30.0, 100.0, 300.0])
    for out in ("theta", "lL"):
        h = PDE.frequency_response(wk, ["tau"], [out])[0, 0]
        ref = np.array([_krylov_H(1j * x, out) for x in wk])
        np.testing.assert_allclose(h, ref, rtol=1e-9)


def test_frequency_response_reciprocity_up_to_1e4():
    w = np.logspace(2, 4, 200)
    H = PDE.frequency_response(w, ["tau", "F"], ["theta", "lL"])
    np.testing.assert_allclose(H[0, 1], H[1, 0], rtol=1e-13)  # theta/F = lL/tau (symmetric system)
    assert np.all(np.isfinite(H))
    with pytest.raises(KeyError, match="no measurement 'nope'"):
        PDE.frequency_response(w, ["tau"], ["nope"])


# Reciprocity over the scaled hub inertia iota = Im/(rho L^3) and payload mu = m/(rho L). Before the
# outputs were read through the boundary balances (boundary.response_rows), theta/F was phi'(0), a
# sum of O(1) basis values cancelling to O(1/(iota lambda^3)): 0.05 % off (and complex) at
# iota = 1e8, 3000 rad/s, 1.9 % at iota = 1e10; l(L)/tau likewise under a heavy payload.
RATIOS = [1e-6, 1e-3, 1.0, 1e3, 1e6, 1e8, 1e10]


@pytest.mark.parametrize("which", ["Im", "m"])
def test_reciprocity_holds_to_round_off_for_any_hub_or_payload(which):
    w = np.logspace(-1, 4.5, 40)  # 0.1 ... 3e4 rad/s: |lambda| = 0.16 ... 92, both bases
    for q in RATIOS:
        p = P.with_(Im=q * P.rho * P.L**3) if which == "Im" else P.with_(m=q * P.rho * P.L)
        H = fm.pde_model(p).frequency_response(w, ["tau", "F"], ["theta", "lL"])
        np.testing.assert_allclose(H[0, 1], H[1, 0], rtol=1e-13, err_msg=f"{which} ratio {q:g}")
        # the undamped plant's H(j omega) is real on the position channels
        assert np.all(np.abs(H.imag) <= 1e-13 * np.abs(H)), (which, q)


@pytest.mark.parametrize("iota", [1e-6, 1.0, 1e4, 1e8, 1e10])
def test_heavy_hub_responses_against_a_hand_solution(iota):
    """Theta is an unknown of the hand solution, so it has no cancellation there for any iota."""
    p = P.with_(Im=iota * P.rho * P.L**3)
    wk = np.array([3.0, 30.0, 100.0, 300.0])
    H = fm.pde_model(p).frequency_response(wk, ["tau", "F"], ["theta", "lL"])
    for i, inp in enumerate(("tau", "F")):
        for o, out in enumerate(("theta", "lL")):
            ref = np.array([_krylov_H(1j * x, out, p, inp) for x in wk])
            np.testing.assert_allclose(H[o, i], ref, rtol=1e-10, err_msg=f"{inp} -> {out}")


def test_heavy_hub_tends_to_the_clamped_hub():
    """Im s^2 theta/F -> the clamped hub's moment EI lxx_0/F as iota -> inf, at the rate 1/iota."""
    w = np.array([30.0, 300.0, 3000.0])
    previous = None
    for iota in (1e8, 1e10, 1e12):
        p = P.with_(Im=iota * P.rho * P.L**3)
        H = fm.pde_model(p).frequency_response(w, ["F"], ["theta", "lxx_0"])
        moment = p.Im * (1j * w) ** 2 * H[0, 0]
        np.testing.assert_allclose(moment, p.EI * H[1, 0], rtol=1e-13)  # the hub's balance, tau = 0
        if previous is not None:
            np.testing.assert_allclose(moment, previous, rtol=10.0 / iota)
        previous = moment


@pytest.mark.parametrize(("channel", "which"), [(("F", "theta"), "Im"), (("tau", "lL"), "m")])
def test_tip_zeros_under_a_heavy_hub_or_payload(channel, which):
    """Tan y = -tanh y does not depend on Im or m; the zero rows read theta (l(L)) through the
    balance of the kept boundary row (before: 0.4 relative error at iota = 1e10).
    """
    z = exact_tip_zeros(P, 6)
    for q in (1e4, 1e8, 1e10):
        p = P.with_(Im=q * P.rho * P.L**3) if which == "Im" else P.with_(m=q * P.rho * P.L)
        zp = fm.pde_model(p).transmission_zeros(*channel, 12)
        np.testing.assert_allclose(np.sort(np.abs(zp.real))[::2], z, rtol=1e-12, err_msg=f"{which} {q:g}")


# --- closed loop --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "law", [BoundaryPD(), BoundaryPD(tip_rate_term=False), JointPD(), BoundaryPDRBF(), AdaptiveBoundary(), RBFNN()]
)
def test_linearization_matches_the_closed_loop_engine(law):
    fd = fm.fd_model(P, 12, tip_shear="node")
    K = linearize(law, P, 0.5)
    fo = fd.first_order()
    Cy = np.array([fo.C[fo.index(s)] for s in K.signals])
    n, nk = fo.n_states, K.n_states
    A = np.block([[fo.A + fo.B[:, :2] @ K.D @ Cy, fo.B[:, :2] @ K.C], [K.B @ Cy, K.A]])
    ev = np.linalg.eigvals(A)
    ref = closed_loop_poles(fd, law)
    np.testing.assert_allclose(np.abs(_match(ref, ev) - ref), 0, atol=1e-9 * np.abs(ref).max())
    assert ev.size == ref.size == n + nk


def _richardson(law, k=7):
    """The k lowest FE closed-loop eigenvalues on fem:10/20/40, extrapolated (order from the data).
    Not fem:80: its round-off (1e-7 on -63.41 with the tip-rate term on one machine's LAPACK, 1e-8 on
    another) is of the size of its discretization error there, which spoils the measured order.
    """
    ref = PDE.closed_loop_poles(law, n=k)
    lev = [_match(ref, closed_loop_poles(fm.fem_model(P, n), law)) for n in (10, 20, 40)]
    e1, e2 = lev[0] - lev[1], lev[1] - lev[2]
    order = np.log2(np.abs(e1) / np.abs(e2))
    return ref, lev[2] - e2 / (2 ** np.clip(order, 1, 6)[...] - 1), lev, order


@pytest.mark.parametrize("tip_rate", [True, False])
def test_boundary_pd_poles_against_extrapolated_fem(tip_rate):
    law = BoundaryPD(60, 30, 20, tip_rate_term=tip_rate)
    ref, extra, lev, order = _richardson(law)
    err = np.abs(np.array(lev) - ref) / np.abs(ref)  # (3 levels, 7 poles)
    errx = np.abs(extra - ref) / np.abs(ref)
    clean = (order > 3.5) & (order < 4.5)  # FE converges at 4th order towards the PDE value
    assert clean.sum() >= 5
    assert np.all(errx[clean] <= np.maximum(0.3 * err[2, clean], 2e-8))  # extrapolation closes in
    # the two slowest (real) poles: FE round-off grows with refinement (docs/model.md §5.3), the
    # coarsest mesh already agrees to 1.5e-9; extrapolated from fem:10/20/40 the others reach 2.5e-8
    assert np.all(np.minimum(err.min(axis=0), errx) < 5e-8)


def _hand_det(s, kp=60.0, kd=30.0, k=20.0, c=None):
    """BoundaryPD closed-loop determinant from (M2)-(M4) and (C1), unscaled Krylov basis, long double."""
    s = np.clongdouble(s)
    EI, rho, L, Im, m = (np.longdouble(v) for v in (P.EI, P.rho, P.L, P.Im, P.m))
    c = m if c is None else np.longdouble(c)
    b4 = -rho * s**2 / EI
    b = b4 ** np.longdouble(0.25)
    ch, sh, cs, sn = np.cosh(b * L), np.sinh(b * L), np.cos(b * L), np.sin(b * L)
    K = [(ch + cs) / 2, (sh + sn) / (2 * b), (ch - cs) / (2 * b**2), (sh - sn) / (2 * b**3)]

    def d(kk, j):
        return K[kk - j] if kk >= j else b4 * K[kk - j + 4]

    # F = -k (s l(L) - lxxx) + c s lxxx: tip row m s^2 l - EI lxxx - F = 0
    row_hub = [Im * s**2 + kd * s + kp, -EI, 0]
    row_m = [d(kk, 2) for kk in (1, 2, 3)]
    row_tip = [(m * s**2 + k * s) * d(kk, 0) - (EI + k + c * s) * d(kk, 3) for kk in (1, 2, 3)]
    A = np.array([row_hub, row_m, row_tip], dtype=np.clongdouble)
    return complex(np.linalg.det(A.astype(complex)))


def test_poles_annihilate_an_independent_determinant():
    poles = PDE.closed_loop_poles(BoundaryPD(), n=12)
    for z in poles:
        f0 = abs(_hand_det(z))
        f1 = abs(_hand_det(z * (1 + 1e-6)))
        assert f0 < 1e-4 * f1, (z, f0, f1)


def test_root_count_confirms_every_pole():
    law = BoundaryPD()
    poles = PDE.closed_loop_poles(law, n=24)
    radii = np.sqrt(np.abs(poles[:-1]) * np.abs(poles[1:]))
    for R in radii[np.abs(poles[1:]) > np.abs(poles[:-1]) * 1.001][::3]:
        assert PDE.count_poles(law, R) == int(np.sum(np.abs(poles) < R))
    # a law with hidden modes (RBF weights the linearization never excites) and a double root
    pr = PDE.closed_loop_poles(RBFNN(), n=16)
    assert np.sum(np.abs(pr + 2) < 1e-6) == 10  # 8 hidden at -2, and -k1 = -lambda*sigma = -2 twice


def test_analysis_dispatch_and_specs():
    assert isinstance(build_model("pde", P), fm.PDEModel) and parse_spec("pde").kind == "pde"
    lam = closed_loop_poles(PDE, BoundaryPD(), n=6)
    assert lam.size == 6 and np.all(np.diff(lam.real) <= 0)
    np.testing.assert_allclose(lam.real.max(), -1.7315599, rtol=1e-7)
    poles, zeros = poles_zeros(PDE, "tau", "lL")
    assert poles[0] == 0 and np.allclose(np.abs(poles[2]), fm.exact_frequencies(P, 1)[0])
    np.testing.assert_allclose(np.abs(zeros[0]), exact_tip_zeros(P, 1)[0], rtol=1e-10)


def test_observer_design_on_the_pde_matches_fem():
    lqg = design_lqg(fm.assumed_modes(P, 1))
    pp = PDE.closed_loop_poles(lqg, n=12)
    pf = closed_loop_poles(fm.fem_model(P, 40), lqg)
    np.testing.assert_allclose(_match(pp, pf), pp, rtol=1e-5)
    assert pp.real.max() > 0.05  # the spillover instability of docs/spillover.md §3 is the PDE's


def test_high_frequency_damping_against_the_roots():
    law = BoundaryPD()
    hfd = PDE.high_frequency_damping(law)
    poles = PDE.closed_loop_poles(law, n=60)
    top = poles[np.abs(poles.imag) > 5e3]
    gap = np.abs(top.real - hfd)
    assert hfd < -1.0 and gap[-1] < 0.01 * abs(hfd)
    assert np.all(np.diff(gap[::2]) < 0)  # the branch approaches the limit monotonically
    assert PDE.high_frequency_damping(BoundaryPD(tip_rate_term=False)) == 0.0
    p0 = PDE.closed_loop_poles(BoundaryPD(tip_rate_term=False), n=60)
    assert np.all(np.diff(p0[np.abs(p0.imag) > 1e3].real[::2]) > 0)  # Re -> 0 from below


# --- weak laws ----------------------------------------------------------------------------------
# Gains near 0 split the rigid double root at 0 into a pair of modulus sqrt(kp/J), far below the
# FE's round-off: with tolerances floored at |s| = 1 (and the pair's conjugate inside the
# multiplicity circle) gains <= 1e-8 were refused ("the argument principle counts 2, Newton found
# 4") and gains of 1e-30 came out as a spurious real double root +1.09e-15.
@pytest.mark.parametrize("g", [1e-8, 1e-30, 1e-100, 1e-300])
def test_weak_hub_law_against_the_rigid_body(g):
    law = JointPD(kp=g, kd=g)
    for n in (1, 2, 3, 4, 20):  # every n is counted complete
        assert PDE.closed_loop_poles(law, n=n).size == n
    lam = PDE.closed_loop_poles(law, n=6)
    ref = np.roots([P.J, g, g])  # J s^2 + kd s + kp: the rigid body, elastic coupling ~ |s/omega_1|^2
    np.testing.assert_allclose(_match(ref, lam[:2]), ref, rtol=1e-14 + 0.05 * g)
    w = fm.exact_frequencies(P, 2)  # the elastic modes barely move
    np.testing.assert_allclose(np.abs(lam[2:6]), np.repeat(w, 2), rtol=1e-13 + g)


@pytest.mark.parametrize("g", [1e-6, 1e-8, 1e-10])
def test_weak_boundary_law_against_fem(g):
    law = BoundaryPD(kp=g, kd=g, k=g)
    lam = PDE.closed_loop_poles(law, n=8)
    # |s| of the rigid pair: sqrt(kp/J), up to the elastic coupling (measured 0.06 g relative)
    np.testing.assert_allclose(np.abs(lam[:2]), np.sqrt(g / P.J), rtol=1e-13 + 0.2 * g)
    pf = _match(lam, closed_loop_poles(fm.fem_model(P, 40), law))
    # measured: 4.5e-6 on the rigid pair (the FE's round-off near its defective 0), <= 9e-7 else
    np.testing.assert_allclose(pf, lam, rtol=2e-5)
    if g == 1e-6:  # its damping, 1.2 % above (kd + k L^2)/(2J): fem:40 has it to 5.8e-6 with one BLAS
        # thread and 4.4e-4 with several (the FE's round-off on a real part of 1.8e-3 |s|)
        np.testing.assert_allclose(pf[:2].real, lam[:2].real, rtol=2e-3)
        assert abs(lam[0].real / (-(g + g * P.L**2) / (2 * P.J)) - 1) > 0.01


def test_gains_below_the_normal_range_are_refused():
    with pytest.raises(ValueError, match="below the smallest normal double"):
        PDE.closed_loop_poles(JointPD(kp=1e-310, kd=1.0), n=4)
