"""The corrected Lyapunov conditions with viscous damping mu and hub friction B (docs/lyapunov.md §1.2).

The references are independent of flexmodal's algebra: the damped terms are re-derived here by
hand, and the identity (L2d) and the bound Hdot <= -eps1*int(EI y_xx^2) - ... are evaluated on
polynomial states with a numpy Gauss quadrature of the PDE's own right-hand side (no
integration by parts, no flexmodal.lyapunov.functional).
"""

from __future__ import annotations

import argparse
import json

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
import scipy.linalg as sla
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from numpy.polynomial import Legendre, Polynomial

import flexmodal
from flexmodal import PAPER, fd_model
from flexmodal.cli.lyapunov import add_arguments as add_cli_arguments
from flexmodal.cli.lyapunov import run as run_cli
from flexmodal.controllers import build_controller
from flexmodal.lyapunov import best_decay, conditions, energy_balance, feasible_alpha, region_plot

GAINS = dict(kp=60.0, kd=30.0, k=20.0)
#: Table 1 with the damping of the task: mu = 0.05 N s/m^2, B = 0.02 N m s/rad.
DAMPED = PAPER.with_(viscous=0.05, hub_damping=0.02)
#: A plant with L != 1 and EI, rho != Table 1, so that every power of L, EI and rho shows.
ODD = PAPER.with_(EI=2.2, rho=0.4, L=1.7, Im=0.3, m=0.2)


def _delta4(p):
    """delta4 = (L/2) sqrt(rho/EI), docs/lyapunov.md §1.2 (re-typed here, not imported)."""
    return 0.5 * p.L * np.sqrt(p.rho / p.EI)


# ------------------------------------------------------------------------------------------------
# mu = B = 0: today's corrected reports, bit for bit
# ------------------------------------------------------------------------------------------------
# conditions(...).to_dict() of the corrected variant and best_decay(PAPER, 60, 30, 20).to_dict(),
# written by the code before damping was taken (commit 0e68c42): (plant changes, (kp, kd, k,
# alpha, delta1, delta2), report).
TODAY = [
    (
        {},
        [60, 30, 20, 0.25, None, 1.0],
        {
            "variant": "corrected",
            "alpha": 0.25,
            "alpha_max": 1.0,
            "alpha1": 0.25,
            "alpha2": 0.75,
            "alpha3": 1.25,
            "eta0": 0.026515151515151516,
            "eta1": 0.02625,
            "eta2": 2.625,
            "eps1": 0.125,
            "eps2": 0.125,
            "eps3": 28.1,
            "eps4": 6.75,
            "eps5": 19.973484848484848,
            "lambda0": 0.225,
            "decay_rate": 0.18,
            "feasible": True,
            "failing": [],
            "failing_names": [],
            "kp": 60.0,
            "kd": 30.0,
            "k": 20.0,
            "delta1": 0.5,
            "delta2": 1.0,
            "params": {
                "EI": 3.0,
                "rho": 0.21,
                "L": 1.0,
                "Im": 0.1,
                "m": 0.15,
                "kelvin_voigt": 0.0,
                "viscous": 0.0,
                "hub_damping": 0.0,
            },
        },
    ),
    (
        {},
        [60, 30, 20, 0.9, 0.4, 0.6],
        {
            "variant": "corrected",
            "alpha": 0.9,
            "alpha_max": 1.0,
            "alpha1": 0.9,
            "alpha2": 0.09999999999999998,
            "alpha3": 1.9,
            "eta0": 0.10183189655172414,
            "eta1": 0.0945,
            "eta2": 1.3125,
            "eps1": 0.63,
            "eps2": 0.45,
            "eps3": 18.66,
            "eps4": 35.64,
            "eps5": 19.898168103448278,
            "lambda0": 0.9,
            "decay_rate": 0.4736842105263158,
            "feasible": True,
            "failing": [],
            "failing_names": [],
            "kp": 60.0,
            "kd": 30.0,
            "k": 20.0,
            "delta1": 0.4,
            "delta2": 0.6,
            "params": {
                "EI": 3.0,
                "rho": 0.21,
                "L": 1.0,
                "Im": 0.1,
                "m": 0.15,
                "kelvin_voigt": 0.0,
                "viscous": 0.0,
                "hub_damping": 0.0,
            },
        },
    ),
    (
        {},
        [60, 30, 20, 1.2, None, 1.0],
        {
            "variant": "corrected",
            "alpha": 1.2,
            "alpha_max": 1.0,
            "alpha1": 1.2,
            "alpha2": -0.19999999999999996,
            "alpha3": 2.2,
            "eta0": 0.14078212290502792,
            "eta1": 0.126,
            "eta2": 1.2000000000000002,
            "eps1": 0.5999999999999999,
            "eps2": 0.6,
            "eps3": 20.88,
            "eps4": 32.4,
            "eps5": 19.859217877094974,
            "lambda0": 1.0799999999999998,
            "decay_rate": 0.4909090909090908,
            "feasible": False,
            "failing": [
                "alpha = 1.2 is outside (0, alpha_max = 1): alpha1 = 1.2 >= 1, set by the alpha*L term "
                "(rho*l_t^2 entry), so H >= alpha2*(W1 + W2) > 0 fails (eq. (20)-(21))"
            ],
            "failing_names": ["alpha1<1"],
            "kp": 60.0,
            "kd": 30.0,
            "k": 20.0,
            "delta1": 0.5,
            "delta2": 1.0,
            "params": {
                "EI": 3.0,
                "rho": 0.21,
                "L": 1.0,
                "Im": 0.1,
                "m": 0.15,
                "kelvin_voigt": 0.0,
                "viscous": 0.0,
                "hub_damping": 0.0,
            },
        },
    ),
    (
        {"L": 2.5, "Im": 0.0, "m": 0.0},
        [60, 30, 20, 0.1, None, 1.0],
        {
            "variant": "corrected",
            "alpha": 0.1,
            "alpha_max": 0.4,
            "alpha1": 0.25,
            "alpha2": 0.75,
            "alpha3": 1.25,
            "eta0": 0.027343750000000003,
            "eta1": 0.026250000000000002,
            "eta2": 0.6562499999999996,
            "eps1": 0.05000000000000002,
            "eps2": 0.05,
            "eps3": 29.25,
            "eps4": 2.88,
            "eps5": 19.97265625,
            "lambda0": 0.096,
            "decay_rate": 0.07680000000000001,
            "feasible": True,
            "failing": [],
            "failing_names": [],
            "kp": 60.0,
            "kd": 30.0,
            "k": 20.0,
            "delta1": 0.08,
            "delta2": 1.0,
            "params": {
                "EI": 3.0,
                "rho": 0.21,
                "L": 2.5,
                "Im": 0.0,
                "m": 0.0,
                "kelvin_voigt": 0.0,
                "viscous": 0.0,
                "hub_damping": 0.0,
            },
        },
    ),
    (
        {"EI": 1.7, "rho": 0.5, "L": 0.7, "Im": 0.3, "m": 0.4},
        [10, 12, 3, 0.3, 0.8, 0.2],
        {
            "variant": "corrected",
            "alpha": 0.3,
            "alpha_max": 1.0,
            "alpha1": 0.3,
            "alpha2": 0.7,
            "alpha3": 1.3,
            "eta0": 0.05429450661241098,
            "eta1": 0.0525,
            "eta2": 1.5884375,
            "eps1": 0.2148,
            "eps2": 0.15,
            "eps3": 7.410000000000001,
            "eps4": 1.7088,
            "eps5": 2.945705493387589,
            "lambda0": 0.3,
            "decay_rate": 0.23076923076923075,
            "feasible": True,
            "failing": [],
            "failing_names": [],
            "kp": 10.0,
            "kd": 12.0,
            "k": 3.0,
            "delta1": 0.8,
            "delta2": 0.2,
            "params": {
                "EI": 1.7,
                "rho": 0.5,
                "L": 0.7,
                "Im": 0.3,
                "m": 0.4,
                "kelvin_voigt": 0.0,
                "viscous": 0.0,
                "hub_damping": 0.0,
            },
        },
    ),
    (
        {},
        [5, 30, 0.01, 0.5, None, 1.0],
        {
            "variant": "corrected",
            "alpha": 0.5,
            "alpha_max": 1.0,
            "alpha1": 0.5,
            "alpha2": 0.5,
            "alpha3": 1.5,
            "eta0": 0.0537542662116041,
            "eta1": 0.0525,
            "eta2": 2.25,
            "eps1": 0.25,
            "eps2": 0.25,
            "eps3": 26.2,
            "eps4": -14.0,
            "eps5": -0.043754266211604095,
            "lambda0": -5.6,
            "decay_rate": -3.733333333333333,
            "feasible": False,
            "failing": [
                "eps4 = alpha*(kp - kd*delta2 - 2*EI*L*delta1) = -14 < 0: the -alpha*kd*delta2 term (Young "
                "bound of the hub cross term alpha*kd*e*e_t) exceeds alpha*kp (15 >= 2.5); eps4/alpha = -28 for "
                "every alpha > 0",
                "eps5 = k - eta0 = -0.04375 < 0: the -eta0 term (tip velocity absorbed into u_alpha^2, eq. "
                "(32)) exceeds k (0.05375 >= 0.01)",
            ],
            "failing_names": ["eps4", "eps5"],
            "kp": 5.0,
            "kd": 30.0,
            "k": 0.01,
            "delta1": 0.5,
            "delta2": 1.0,
            "params": {
                "EI": 3.0,
                "rho": 0.21,
                "L": 1.0,
                "Im": 0.1,
                "m": 0.15,
                "kelvin_voigt": 0.0,
                "viscous": 0.0,
                "hub_damping": 0.0,
            },
        },
    ),
]
TODAY_BEST = {
    "variant": "corrected",
    "feasible": True,
    "decay_rate": 0.44977488742553534,
    "alpha": 0.9989999999192517,
    "delta1": 0.5,
    "delta2": 1.0,
    "kp": 60.0,
    "kd": 30.0,
    "k": 20.0,
    "free": ["alpha"],
    "active": ["eps4", "alpha1<1"],
    "binding": None,
    "reason": None,
    "report": {
        "variant": "corrected",
        "alpha": 0.9989999999192517,
        "alpha_max": 1.0,
        "alpha1": 0.9989999999192517,
        "alpha2": 0.0010000000807482978,
        "alpha3": 1.9989999999192518,
        "eta0": 0.11277336289456147,
        "eta1": 0.10489499999152142,
        "eta2": 1.5015000001211225,
        "eps1": 0.4994999999596258,
        "eps2": 0.49949999995962585,
        "eps3": 22.407600000613684,
        "eps4": 26.972999997819798,
        "eps5": 19.88722663710544,
        "lambda0": 0.8990999999273266,
        "decay_rate": 0.44977488742553534,
        "feasible": True,
        "failing": [],
        "failing_names": [],
        "kp": 60.0,
        "kd": 30.0,
        "k": 20.0,
        "delta1": 0.5,
        "delta2": 1.0,
        "params": {
            "EI": 3.0,
            "rho": 0.21,
            "L": 1.0,
            "Im": 0.1,
            "m": 0.15,
            "kelvin_voigt": 0.0,
            "viscous": 0.0,
            "hub_damping": 0.0,
        },
    },
}


def _plain(d):
    return json.loads(json.dumps(d))


@pytest.mark.parametrize("case", range(len(TODAY)))
def test_undamped_corrected_report_is_todays_bit_for_bit(case):
    changes, args, ref = TODAY[case]
    p = PAPER.with_(**changes) if changes else PAPER
    for q in (p, p.with_(viscous=0.0, hub_damping=0.0)):
        r = conditions(q, *args[:4], "corrected", *args[4:])
        assert _plain(r.to_dict()) == ref


def test_undamped_best_decay_is_todays_bit_for_bit():
    assert _plain(best_decay(PAPER, **GAINS).to_dict()) == TODAY_BEST


# ------------------------------------------------------------------------------------------------
# the damped terms, by hand
# ------------------------------------------------------------------------------------------------
CASES = [(PAPER, 0.25, None, 1.0), (PAPER, 0.9, 0.4, 0.6), (ODD, 0.3, None, 1.0), (ODD, 0.45, 0.3, 2.5)]


@pytest.mark.parametrize("p, alpha, d1, d2", CASES)
@pytest.mark.parametrize("B", [0.02, 0.7])
def test_hub_friction_adds_B_minus_alpha_B_over_4delta3_to_eps3(p, alpha, d1, d2, B):
    """delta3 = delta2: eps3 += B - alpha*B/(4*delta3), eps4 -= alpha*B*delta3; nothing else moves."""
    r0 = conditions(p, **GAINS, alpha=alpha, variant="corrected", delta1=d1, delta2=d2)
    r = conditions(p.with_(hub_damping=B), **GAINS, alpha=alpha, variant="corrected", delta1=d1, delta2=d2)
    d3 = d2
    assert r.eps3 - r0.eps3 == pytest.approx(B - alpha * B / (4 * d3), rel=1e-12, abs=1e-12)
    assert r.eps4 - r0.eps4 == pytest.approx(-alpha * B * d3, rel=1e-9, abs=1e-12)
    for name in ("eps1", "eps2", "eps5", "eta0", "eta1", "eta2", "alpha1", "alpha3", "alpha_max"):
        assert getattr(r, name) == getattr(r0, name), name


@pytest.mark.parametrize("p, alpha, d1, d2", CASES)
def test_hub_friction_is_the_hub_gain_kd_plus_B(p, alpha, d1, d2):
    """-B e_t^2 - alpha*B*e*e_t is -kd e_t^2 - alpha*kd*e*e_t with kd -> kd + B: with the common
    Young weight (Pareto-optimal for alpha*(kd + B)*e*e_t) the conditions are those of kd + B.
    """
    B = 0.37
    r = conditions(p.with_(hub_damping=B), 60, 30, 20, alpha, "corrected", d1, d2)
    r_kd = conditions(p, 60, 30 + B, 20, alpha, "corrected", d1, d2)
    for name in ("eps1", "eps2", "eps3", "eps4", "eps5", "lambda0", "decay_rate"):
        assert getattr(r, name) == pytest.approx(getattr(r_kd, name), rel=1e-12), name


@pytest.mark.parametrize("p, alpha, d1, d2", CASES)
@pytest.mark.parametrize("mu", [0.05, 1.3])
def test_viscous_damping_changes_eps1_eps2_eps4_as_derived(p, alpha, d1, d2, mu):
    EI, rho, L = p.EI, p.rho, p.L
    d4 = _delta4(p)
    r0 = conditions(p, **GAINS, alpha=alpha, variant="corrected", delta1=d1, delta2=d2)
    r = conditions(p.with_(viscous=mu), **GAINS, alpha=alpha, variant="corrected", delta1=d1, delta2=d2)
    # -mu*int(l_t^2) - alpha*mu*int(x l_t l_ex) <= -mu*int(l_t^2) + alpha*mu*L*(d4*int(l_t^2) + int(l_ex^2)/(4 d4))
    # and int(l_ex^2) <= 2 L e^2 + L^2 int(y_xx^2)
    assert r.eps2 - r0.eps2 == pytest.approx((mu - alpha * mu * L * d4) / rho, rel=1e-12)
    assert r.eps1 - r0.eps1 == pytest.approx(-alpha * mu * L * L**2 / (4 * d4 * EI), rel=1e-9)
    assert r.eps4 - r0.eps4 == pytest.approx(-alpha * mu * L * 2 * L / (4 * d4), rel=1e-9)
    for name in ("eps3", "eps5", "eta0", "eta2", "alpha1", "alpha3", "alpha_max"):
        assert getattr(r, name) == getattr(r0, name), name


@pytest.mark.parametrize("p", [DAMPED, ODD.with_(viscous=0.8, hub_damping=1.1)])
@pytest.mark.parametrize("alpha", [0.2, 0.5, 0.95])
def test_positivity_bound_and_decay_rate_with_damping(p, alpha):
    """H has no damping term: alpha1 (L4) is the undamped one; lambda0 and lambda follow (L7)."""
    r = conditions(p, **GAINS, alpha=alpha, variant="corrected")
    EI, rho, L, Im, m = p.EI, p.rho, p.L, p.Im, p.m
    a1 = alpha * max(L, 2 * rho * L**3 / EI, (Im + 2 * rho * L**2) / GAINS["kp"], 1.0)
    assert r.alpha1 == pytest.approx(a1, rel=1e-14)
    lam0 = min(2 * r.eps1, 2 * r.eps2, 2 * r.eps3 / Im, 2 * r.eps4 / GAINS["kp"], 2 * r.eps5 / m)
    assert r.lambda0 == pytest.approx(lam0, rel=1e-14)
    assert r.decay_rate == pytest.approx(lam0 / (1 + a1), rel=1e-14)


def test_table1_damped_numbers():
    """Table 1 gains with mu = 0.05, B = 0.02, by hand at alpha = 0.5 (delta1 = 0.5, delta2 = 1)."""
    r = conditions(DAMPED, **GAINS, alpha=0.5, variant="corrected")
    d4 = 0.5 * np.sqrt(0.07)  # (L/2) sqrt(rho/EI) = 0.1322876
    assert r.eps1 == pytest.approx(0.5 * (1.5 - 1.0 - 0.05 / (4 * d4 * 3)), rel=1e-12)
    assert r.eps2 == pytest.approx(0.25 + (0.05 / 0.21) * (1 - 0.5 * d4), rel=1e-12)
    assert r.eps3 == pytest.approx(30.02 - 0.05 - 0.5 * 30.02 / 4, rel=1e-12)
    assert r.eps4 == pytest.approx(0.5 * (60 - 30.02 - 3 - 0.05 / (2 * d4)), rel=1e-12)
    assert r.feasible and r.lambda0 == pytest.approx(2 * r.eps4 / 60)  # eps4 binds, as undamped (§5)
    best = best_decay(DAMPED, **GAINS)
    assert best.feasible and 0.44 < best.decay_rate < best_decay(PAPER, **GAINS).decay_rate
    free = best_decay(DAMPED, **GAINS, free=("alpha", "delta1", "delta2"))
    assert free.feasible and free.decay_rate > 0.5  # above the undamped ceiling 1/2 of §3


def test_feasible_alpha_on_a_damped_plant_matches_conditions():
    """eps2 = alpha/2 + (mu/rho)(1 - alpha*L*delta4) stays affine in alpha: feasible_alpha's roots hold.

    A small tip gain k = 0.05 ends the interval inside (0, alpha_max), at the root of eps5.
    """
    p = ODD.with_(viscous=0.1, hub_damping=0.4)
    gains = (12.0, 9.0, 0.05)
    fa = feasible_alpha(p, *gains, "corrected")
    assert len(fa.intervals) == 1 and fa.intervals[0][0] == 0.0
    hi = fa.intervals[0][1]
    assert hi < 0.5 * fa.alpha_max and "eps5" in fa.limited_by
    for a in np.linspace(0.0, hi, 9)[1:-1]:
        assert conditions(p, *gains, a, "corrected").feasible
    assert not conditions(p, *gains, hi * (1 + 1e-9), "corrected").feasible
    # the root by hand: eta2 = EI*(1 - a*L/(4*delta1)), eta1 = a*rho*L/2, eps5 = 0 <=> k*(eta2 - eta1) = eta1*eta2
    EI, rho, L, k = p.EI, p.rho, p.L, gains[2]
    d1 = 0.5 / L**2
    c2 = (EI * L / (4 * d1)) * (rho * L / 2)  # a^2 coefficient of eta1*eta2 - k*(eta2 - eta1)
    c1 = -EI * rho * L / 2 - k * (EI * L / (4 * d1) + rho * L / 2)
    root = min(r.real for r in np.roots([c2, c1, k * EI]) if r.real > 0)
    assert hi == pytest.approx(root, rel=1e-10)


def test_region_plot_takes_a_damped_plant():
    fig = region_plot(DAMPED, (1, 120), (1, 60), 20, n=12)
    assert "certified decay rate λ [1/s]" in [ax.get_ylabel() for ax in fig.axes]


def test_report_text_shows_the_damped_formulas():
    text = str(conditions(DAMPED, **GAINS, alpha=0.5, variant="corrected"))
    assert "mu = 0.05 N s/m^2, B = 0.02 N m s/rad" in text and "delta4 = (L/2)*sqrt(rho/EI) = 0.132288" in text
    assert "alpha/2 + (mu/rho)*(1 - alpha*L*delta4)" in text and "kd + B - alpha*Im" in text
    assert "delta4" not in str(conditions(PAPER, **GAINS, alpha=0.5, variant="corrected"))


def test_failing_eps2_is_not_said_to_be_proportional_to_alpha():
    # eps2 = alpha*(1/2 - mu*L*delta4/rho) + mu/rho < 0 needs mu*L*delta4/rho > 1/2 and a large alpha
    p = PAPER.with_(EI=0.05, rho=5.0, L=1.0, viscous=0.5)  # delta4 = 5, mu*L*delta4/rho = 0.5 ... 0.5
    p = p.with_(rho=8.0)  # delta4 = 6.32, mu*L*delta4/rho = 0.395 < 1/2: eps2 > 0 for every alpha
    assert conditions(p, 60, 30, 20, 0.5, "corrected").eps2 > 0
    p = PAPER.with_(EI=0.01, rho=2.0, viscous=1.0)  # delta4 = 7.07, mu*L*delta4/rho = 3.54
    r = conditions(p, 60, 30, 20, 0.5, "corrected")
    assert r.eps2 == pytest.approx(0.25 + 0.5 * (1 - 0.5 * 0.5 * np.sqrt(200.0)), rel=1e-12)
    assert "eps2" in r.failing_names
    msg = r.failing[r.failing_names.index("eps2")]
    assert "mu/rho" in msg and "for every alpha" not in msg


# ------------------------------------------------------------------------------------------------
# independent numerical check: the PDE's Hdot on polynomial states
# ------------------------------------------------------------------------------------------------
_GX, _GW = np.polynomial.legendre.leggauss(48)


def _null_basis(L, n, rows):
    """Legendre polynomials on [0, L] of degree <= n, combined to satisfy ``rows`` (f -> number) = 0.

    The combinations are an orthonormal null space of the constraint matrix in Legendre
    coefficients, so the basis is well conditioned in L^2(0, L).
    """
    leg = [Legendre.basis(j, domain=[0, L]) for j in range(n + 1)]
    C = np.array([[row(f) for f in leg] for row in rows])
    N = sla.null_space(C)
    return [Legendre(N[:, i], domain=[0, L]) for i in range(N.shape[1])]


class PolyStates:
    """States (e, e_t, y, y_t) with y, y_t polynomials: y(0) = y_x(0) = 0, y_xx(L) = 0 (and the
    same for y_t, the rate of those conditions); c = 0 (docs/model.md §3.1).

    ``hdot_pde`` is d/dt H along the PDE: each term of H differentiated in time, with
    rho l_tt = -mu l_t - EI y_xxxx, Im e_tt = tau - B e_t + EI y_xx(0), m u_alpha_t = EI y_xxx(L) -
    k u_alpha (the law F = -k u_alpha + m l_xxxt(L)), l_t = x e_t + y_t and l_t(L) = L e_t + y_t(L).
    """

    def __init__(self, p, kp, kd, k, n=8):
        self.p, self.kp, self.kd, self.k = p, kp, kd, k
        L = p.L
        self.x, self.w = 0.5 * L * (_GX + 1), 0.5 * L * _GW
        rows = (lambda f: f(0.0), lambda f: f.deriv(1)(0.0), lambda f: f.deriv(2)(L))
        basis = _null_basis(L, n, rows)
        self.nb = len(basis)
        self.dim = 2 + 2 * self.nb
        der = lambda f, j: f.deriv(j) if j else f
        self.at_x = {j: np.array([der(f, j)(self.x) for f in basis]) for j in range(5)}
        self.at_L = {j: np.array([der(f, j)(L) for f in basis]) for j in range(4)}
        self.at_0 = {j: np.array([der(f, j)(0.0) for f in basis]) for j in range(3)}

    def integral(self, f):
        return self.w @ f

    def fields(self, z):
        z = np.asarray(z, dtype=float)
        e, et, a, b = z[0], z[1], z[2 : 2 + self.nb], z[2 + self.nb :]
        y = {j: a @ self.at_x[j] for j in range(5)}
        yt = {j: b @ self.at_x[j] for j in range(3)}
        ltL = self.p.L * et + b @ self.at_L[0]
        y3L = a @ self.at_L[3]
        return dict(
            e=e,
            et=et,
            y=y,
            yt=yt,
            lt=self.x * et + yt[0],
            lex=e + y[1],
            lext=et + yt[1],
            y2_0=a @ self.at_0[2],
            y1_L=a @ self.at_L[1],
            y3_L=y3L,
            lt_L=ltL,
            u=ltL - y3L,
        )

    def hdot_pde(self, z, alpha):
        p, f, integral = self.p, self.fields(z), self.integral
        EI, rho, Im, mu, B = p.EI, p.rho, p.Im, p.viscous, p.hub_damping
        e, et, lt = f["e"], f["et"], f["lt"]
        ltt = -(mu * lt + EI * f["y"][4]) / rho
        im_ett = -self.kp * e - self.kd * et - B * et + EI * f["y2_0"]
        m_udot = EI * f["y3_L"] - self.k * f["u"]
        w1 = integral(rho * lt * ltt) + EI * integral(f["y"][2] * f["yt"][2])
        w2 = et * im_ett + self.kp * e * et + f["u"] * m_udot
        wa = alpha * (integral(rho * self.x * ltt * f["lex"]) + integral(rho * self.x * lt * f["lext"]))
        wa += alpha * (Im * et**2 + e * im_ett)
        return w1 + w2 + wa

    def hdot_l2d(self, z, alpha):
        """The identity (L2d) of docs/lyapunov.md §1.2 at c = 0, typed from the page."""
        p, f, integral, a = self.p, self.fields(z), self.integral, alpha
        EI, rho, L, Im, mu, B = p.EI, p.rho, p.L, p.Im, p.viscous, p.hub_damping
        e, et, s, u = f["e"], f["et"], f["y3_L"], f["u"]
        out = -self.kd * et**2 - self.k * u**2 - EI * s**2 - a * EI * L * (e + f["y1_L"]) * s
        out += -1.5 * a * EI * integral(f["y"][2] ** 2) + 0.5 * a * rho * L * f["lt_L"] ** 2
        out += -0.5 * a * integral(rho * f["lt"] ** 2) + a * Im * et**2 - a * self.kp * e**2 - a * self.kd * e * et
        out += -mu * integral(f["lt"] ** 2) - B * et**2 - a * mu * integral(self.x * f["lt"] * f["lex"])
        return out - a * B * e * et

    def bound(self, z, eps):
        p, f, integral = self.p, self.fields(z), self.integral
        e1, e2, e3, e4, e5 = eps
        return -(
            e1 * p.EI * integral(f["y"][2] ** 2)
            + e2 * p.rho * integral(f["lt"] ** 2)
            + e3 * f["et"] ** 2
            + e4 * f["e"] ** 2
            + e5 * f["u"] ** 2
        )

    def w12(self, z):
        p, f, integral = self.p, self.fields(z), self.integral
        return 0.5 * (
            p.rho * integral(f["lt"] ** 2)
            + p.EI * integral(f["y"][2] ** 2)
            + p.Im * f["et"] ** 2
            + self.kp * f["e"] ** 2
            + p.m * f["u"] ** 2
        )

    def matrix(self, q):
        """The symmetric matrix of the quadratic form ``q`` (polarization on the unit vectors)."""
        n, E = self.dim, np.eye(self.dim)
        Q = np.empty((n, n))
        for i in range(n):
            for j in range(i, n):
                Q[i, j] = Q[j, i] = 0.25 * (q(E[i] + E[j]) - q(E[i] - E[j]))
        return Q

    def top(self, q):
        """Return max over the states of q(z)/(W1 + W2)(z), and the largest |q(z)|/(W1 + W2)(z)."""
        ev = sla.eigh(self.matrix(q), self.matrix(self.w12), eigvals_only=True)
        return ev[-1], np.abs(ev).max()


def _eps(r):
    return (r.eps1, r.eps2, r.eps3, r.eps4, r.eps5)


PLANTS = [
    PAPER,
    DAMPED,
    PAPER.with_(hub_damping=0.02),
    PAPER.with_(viscous=0.05),
    ODD.with_(viscous=0.3, hub_damping=0.5),
    ODD.with_(L=0.6, viscous=2.0),
]


@pytest.mark.parametrize("p", PLANTS)
def test_identity_l2d_is_the_pde_derivative(p):
    S = PolyStates(p, **GAINS)
    rng = np.random.default_rng(11)
    for alpha in (0.1, 0.6, 1.7):
        for _ in range(5):
            z = rng.normal(size=S.dim)
            pde, l2d = S.hdot_pde(z, alpha), S.hdot_l2d(z, alpha)
            assert l2d == pytest.approx(pde, rel=1e-11)


def test_the_viscous_term_is_in_the_identity():
    """The identity check can fail: (L2d) without -alpha*mu*int(x l_t l_ex) is not Hdot."""
    S = PolyStates(PAPER.with_(viscous=0.5), **GAINS)
    z = np.random.default_rng(2).normal(size=S.dim)
    z[2 : 2 + S.nb] = 0.0  # y = 0: no y_xxxx, so the viscous term is not lost in round-off
    f = S.fields(z)
    missing = -0.6 * 0.5 * S.integral(S.x * f["lt"] * f["lex"])
    assert abs(missing) > 1e-6 * abs(S.hdot_pde(z, 0.6))
    assert S.hdot_l2d(z, 0.6) - missing != pytest.approx(S.hdot_pde(z, 0.6), rel=1e-9)


@pytest.mark.parametrize("p", PLANTS)
@pytest.mark.parametrize("alpha, d1, d2", [(0.25, None, 1.0), (0.6, 0.3, 0.45), (0.999, None, 1.0), (1.4, 0.9, 3.0)])
def test_bound_holds_on_every_polynomial_state(p, alpha, d1, d2):
    """The max over the state space (degree <= 8) of (Hdot - bound)/(W1 + W2) <= 0, with the reported eps;
    and Hdot <= -lambda0 (W1 + W2) when certified. alpha beyond alpha_max is fine: the bound of
    §2 does not need H > 0.
    """
    r = conditions(p, **GAINS, alpha=alpha, variant="corrected", delta1=d1, delta2=d2)
    if not np.isfinite(r.eps5):  # eta2 <= eta1: the tip bound of §2 does not exist
        assert "eta2>eta1" in r.failing_names and p.L > 1
        return
    S = PolyStates(p, **GAINS)
    top, scale = S.top(lambda z: S.hdot_pde(z, alpha) - S.bound(z, _eps(r)))
    assert top <= 1e-11 * scale
    if r.feasible:
        top_hdot, scale = S.top(lambda z: S.hdot_pde(z, alpha))
        assert top_hdot <= -r.lambda0 + 1e-11 * scale


def _visc_share(p):
    return (0.0, 0.5 * p.viscous * p.L * _delta4(p) / p.rho, 0.0, 0.0, 0.0)


def _hub_eps3(p):
    return (0.0, 0.0, 0.5 * p.hub_damping / 4, 0.0, 0.0)


def _hub_eps4(p):
    return (0.0, 0.0, 0.0, 0.5 * p.hub_damping, 0.0)


@pytest.mark.parametrize(
    "damping, wrong",
    [
        (dict(viscous=0.05), _visc_share),
        (dict(hub_damping=0.5), _hub_eps3),
        (dict(hub_damping=0.5), _hub_eps4),
    ],
    ids=[
        "eps2 without alpha*mu*L*delta4/rho",
        "eps3 with all of B",
        "eps4 without B",
    ],
)
def test_the_bound_check_has_teeth(damping, wrong):
    """The same check fails for terms that are not derived (alpha = 0.5): each leaves out one Young
    share of §1.2.

    The viscous shares of eps1 and eps4 are not tight, so leaving them out is not caught on these
    states: the bound int(l_ex^2) <= 2 L e^2 + L^2 int(y_xx^2) has slack.
    """
    p, alpha = PAPER.with_(**damping), 0.5
    r = conditions(p, **GAINS, alpha=alpha, variant="corrected")
    S = PolyStates(p, **GAINS)
    top, scale = S.top(lambda z: S.hdot_pde(z, alpha) - S.bound(z, _eps(r)))
    assert top <= 1e-11 * scale
    eps = np.add(_eps(r), wrong(p))
    top, scale = S.top(lambda z: S.hdot_pde(z, alpha) - S.bound(z, eps))
    assert top > 1e-8 * scale


def test_bound_at_the_best_damped_certificate():
    """At best_decay's optimum with alpha, delta1, delta2 free (lambda > 1/2): Hdot <= -lambda0 (W1 + W2)."""
    best = best_decay(DAMPED, **GAINS, free=("alpha", "delta1", "delta2"))
    r = best.report
    S = PolyStates(DAMPED, **GAINS)
    top, scale = S.top(lambda z: S.hdot_pde(z, r.alpha) - S.bound(z, _eps(r)))
    assert top <= 1e-11 * scale
    top_hdot, scale = S.top(lambda z: S.hdot_pde(z, r.alpha))
    assert top_hdot <= -r.lambda0 + 1e-11 * scale
    assert r.lambda0 > 1.0  # the ceiling 2*eps2 = alpha < 1 of the undamped set is passed


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    L=st.floats(0.3, 3.0),
    EI=st.floats(0.5, 10.0),
    rho=st.floats(0.05, 2.0),
    Im=st.floats(0.01, 1.0),
    m=st.floats(0.01, 1.0),
    gains=st.tuples(st.floats(1.0, 200.0), st.floats(0.1, 100.0), st.floats(0.1, 100.0)),
    alpha=st.floats(0.01, 2.0),
    d=st.tuples(st.floats(0.05, 5.0), st.floats(0.05, 5.0)),
    mu=st.floats(0.0, 2.0),
    B=st.floats(0.0, 2.0),
    seed=st.integers(0, 2**31),
)
def test_bound_holds_for_random_plants_and_states(L, EI, rho, Im, m, gains, alpha, d, mu, B, seed):
    p = flexmodal.Manipulator(EI=EI, rho=rho, L=L, Im=Im, m=m, viscous=mu, hub_damping=B)
    kp, kd, k = gains
    r = conditions(p, kp, kd, k, alpha, "corrected", d[0] / L**2, d[1])
    assume(np.isfinite(r.eps5))  # eta2 > eta1: otherwise the tip bound of §2 does not exist
    S = PolyStates(p, kp, kd, k, n=6)
    rng = np.random.default_rng(seed)
    for z in rng.normal(size=(20, S.dim)) * rng.lognormal(0.0, 1.0, size=S.dim):
        hdot, b = S.hdot_pde(z, alpha), S.bound(z, _eps(r))
        assert hdot <= b + 1e-10 * (abs(hdot) + abs(b))
    top, scale = S.top(lambda z: S.hdot_pde(z, alpha) - S.bound(z, _eps(r)))
    assert top <= 1e-10 * scale


def test_kelvin_voigt_identity_has_the_uncontrolled_terms():
    """With c > 0 (sigma = y_xx + c y_xxt, sigma(L) = 0, lxxx_L = sigma_x(L)) the PDE's Hdot is (L2d)
    with sigma_x(L) for y_xxx(L), plus -c EI int(y_xxt^2) - alpha c EI int(y_xx y_xxt) +
    alpha c EI int(x y_xx y_xxxt) + alpha EI L y_xx(L)^2/2 (docs/lyapunov.md §1.2); y_xx(L) =
    -c y_xxt(L) is not 0, and the last term is needed.
    """
    EI, rho, L, Im, mu, B, c = 2.2, 0.4, 1.7, 0.3, 0.3, 0.5, 0.07
    kp, kd, k, a = 60.0, 30.0, 20.0, 0.4
    rng = np.random.default_rng(5)
    x, w = 0.5 * L * (_GX + 1), 0.5 * L * _GW

    def integral(f):
        return w @ f

    free = _null_basis(L, 8, (lambda f: f(0.0), lambda f: f.deriv(1)(0.0)))
    clamped = _null_basis(L, 8, (lambda f: f(0.0), lambda f: f.deriv(1)(0.0), lambda f: f.deriv(2)(L)))
    for _ in range(4):
        yt = sum(g * v for g, v in zip(free, rng.normal(size=len(free)), strict=True))
        y = sum(g * v for g, v in zip(clamped, rng.normal(size=len(clamped)), strict=True))
        y = y - c * yt.deriv(2)(L) * Legendre.cast(Polynomial([0.0, 0.0, 0.5]), domain=[0, L])  # sigma(L) = 0
        assert abs(y.deriv(2)(L) + c * yt.deriv(2)(L)) < 1e-12 and abs(y.deriv(2)(L)) > 1e-3
        e, et = rng.normal(size=2)

        def sigma(j, xx, y=y, yt=yt):
            return y.deriv(j + 2)(xx) + c * yt.deriv(j + 2)(xx)

        lt, lex, lext = x * et + yt(x), e + y.deriv(1)(x), et + yt.deriv(1)(x)
        ltt = -(mu * lt + EI * sigma(2, x)) / rho
        im_ett = -kp * e - kd * et - B * et + EI * sigma(0, 0.0)
        ltL = L * et + yt(L)
        u = ltL - sigma(1, L)
        pde = integral(rho * lt * ltt) + EI * integral(y.deriv(2)(x) * yt.deriv(2)(x))
        pde += et * im_ett + kp * e * et + u * (EI * sigma(1, L) - k * u)
        pde += a * (integral(rho * x * ltt * lex) + integral(rho * x * lt * lext) + Im * et**2 + e * im_ett)
        s, y2, y2t, y3t = sigma(1, L), y.deriv(2)(x), yt.deriv(2)(x), yt.deriv(3)(x)
        l2d = -kd * et**2 - k * u**2 - EI * s**2 - a * EI * L * (e + y.deriv(1)(L)) * s - 1.5 * a * EI * integral(y2**2)
        l2d += 0.5 * a * rho * L * ltL**2 - 0.5 * a * integral(rho * lt**2) + a * Im * et**2 - a * kp * e**2
        l2d += -a * kd * e * et - mu * integral(lt**2) - B * et**2 - a * mu * integral(x * lt * lex) - a * B * e * et
        l2d += -c * EI * integral(y2t**2) - a * c * EI * integral(y2 * y2t) + a * c * EI * integral(x * y2 * y3t)
        edge = 0.5 * a * EI * L * y.deriv(2)(L) ** 2
        assert l2d + edge == pytest.approx(pde, rel=1e-11)
        assert l2d != pytest.approx(pde, rel=1e-9)


# ------------------------------------------------------------------------------------------------
# what is refused
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("variant", ["corrected", "paper"])
def test_kelvin_voigt_is_refused_with_the_reason(variant):
    p = DAMPED.with_(kelvin_voigt=1e-4)
    with pytest.raises(ValueError, match=r"kelvin_voigt = 0\.0001") as exc:
        conditions(p, **GAINS, alpha=0.5, variant=variant)
    msg = str(exc.value)
    assert "y_xxxt" in msg and "-c*EI*int(y_xxt^2)" in msg and "modified multiplier" in msg
    for call in (
        lambda: feasible_alpha(p, **GAINS, variant=variant),
        lambda: best_decay(p, **GAINS, variant=variant),
        lambda: region_plot(p, (1, 120), (1, 60), 20, variant, n=4),
    ):
        with pytest.raises(ValueError, match=r"kelvin_voigt.*modified multiplier"):
            call()


@pytest.mark.parametrize("damping", [dict(viscous=0.05), dict(hub_damping=0.02), dict(viscous=0.05, hub_damping=0.02)])
def test_the_printed_set_refuses_any_damping(damping):
    p = PAPER.with_(**damping)
    match = r"p is damped \(.*\): the paper ε-conditions .* derived for the undamped beam, docs/lyapunov.md"
    for call in (
        lambda: conditions(p, **GAINS, alpha=0.25, variant="paper"),
        lambda: feasible_alpha(p, **GAINS, variant="paper"),
        lambda: best_decay(p, **GAINS, variant="paper"),
        lambda: region_plot(p, (1, 120), (1, 60), 20, "paper", n=4),
    ):
        with pytest.raises(ValueError, match=match):
            call()
    assert conditions(p, **GAINS, alpha=0.25, variant="corrected").feasible


def test_run_diagnostics_still_refuse_a_viscous_run():
    """The energy identity (L9) of §9 is the undamped one: energy_balance keeps refusing mu > 0."""
    run = flexmodal.simulate(fd_model(PAPER.with_(viscous=0.05), 10), build_controller("BoundaryPD"), 0.02)
    with pytest.raises(ValueError, match="the run's plant is damped"):
        energy_balance(run)


# ------------------------------------------------------------------------------------------------
# command line
# ------------------------------------------------------------------------------------------------
def _run(argv):
    parser = add_cli_arguments(argparse.ArgumentParser(prog="flexmodal lyapunov"))
    return run_cli(parser.parse_args(argv))


def test_cli_corrected_on_a_viscous_plant(capsys):
    assert _run(["--viscous", "0.05", "--variant", "corrected"]) in (0, 1)
    out = capsys.readouterr().out
    assert "mu = 0.05 N s/m^2" in out and "corrected variant: certified" in out


def test_cli_default_on_a_damped_plant_says_the_paper_set_does_not_apply(capsys):
    assert _run(["--viscous", "0.05", "--hub-damping", "0.02"]) == 0  # the corrected set decides
    out = capsys.readouterr().out
    assert "paper variant: does not apply: p is damped (viscous = 0.05, hub_damping = 0.02)" in out
    assert "undamped beam" in out and "corrected variant: certified" in out
    assert "Lyapunov conditions, paper variant" not in out


def test_cli_default_json_on_a_damped_plant(capsys):
    assert _run(["--hub-damping", "0.02", "--alpha", "0.5", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["paper"]["applies"] is False and "undamped beam" in d["paper"]["reason"]
    r0 = conditions(PAPER, **GAINS, alpha=0.5, variant="corrected")
    assert d["corrected"]["eps3"] == pytest.approx(r0.eps3 + 0.02 - 0.5 * 0.02 / 4, rel=1e-12)


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--viscous", "0.05", "--variant", "paper"], "undamped beam"),
        (["--kelvin-voigt", "1e-4"], "modified multiplier"),
        (["--kelvin-voigt", "1e-4", "--variant", "corrected"], "kelvin_voigt"),
    ],
)
def test_cli_refusals_exit_2(argv, words, capsys):
    assert _run(argv) == 2
    assert words in capsys.readouterr().err
