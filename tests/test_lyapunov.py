"""Tests of flexmodal.lyapunov against hand arithmetic, analytic roots and brute-force grids."""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flexmodal import PAPER, Manipulator
from flexmodal.cli import build_parser
from flexmodal.cli.lyapunov import add_arguments as add_cli_arguments
from flexmodal.cli.lyapunov import run as run_cli
from flexmodal.lyapunov import (
    CHECKS,
    ConditionReport,
    best_decay,
    conditions,
    feasible_alpha,
    region_plot,
)
from flexmodal.lyapunov.optimize import MAX_GAIN

GAINS = dict(kp=60.0, kd=30.0, k=20.0)
ROOT = Path(__file__).resolve().parents[1]


def _flat(intervals):
    return [e for iv in intervals for e in iv]


# ------------------------------------------------------------------------------------------------
# hand arithmetic, Table 1 (EI = 3, rho = 0.21, L = 1, Im = 0.1, m = 0.15; kp 60, kd 30, k 20)
# ------------------------------------------------------------------------------------------------
def test_paper_variant_at_alpha_quarter_by_hand():
    r = conditions(PAPER, **GAINS, alpha=0.25, variant="paper")
    # eps1 = 0.25*(1.5 - 2*1 - 2*1/3) = 0.25*(-7/6) = -0.291667
    assert r.eps1 == pytest.approx(0.25 * (1.5 - 2 - 2 / 3), abs=1e-12)
    assert r.eps1 == pytest.approx(-0.29167, abs=1e-5)
    assert r.eps2 == pytest.approx(0.125)  # 0.25/2
    assert r.eps3 == pytest.approx(30 - 0.025 - 7.5)  # kd - a*Im - a*kd = 22.475
    assert r.eps4 == pytest.approx(15 - 7.5 - 1.5 - 0.5)  # a*kp - a*kd - 2a*EI*L - 2a*L^2 = 5.5
    assert r.eta1 == pytest.approx(0.5 * 0.25 * 0.21)  # 0.02625
    assert r.eta2 == pytest.approx(3 - 0.75)  # EI - a*EI*L = 2.25
    assert r.eta0 == pytest.approx(0.02625 * 2.25 / (2.25 - 0.02625))  # 0.026560
    assert r.eps5 == pytest.approx(20 - 0.02625 * 2.25 / 2.22375)  # 19.97344
    # alpha1 = max(2*0.25, 2*0.25*0.21/3, 2*0.25*(0.1 + 0.42)/60, 2*0.25) = 0.5
    assert (r.alpha1, r.alpha2, r.alpha3, r.alpha_max) == pytest.approx((0.5, 0.5, 1.5, 0.5))
    # lambda0 = min(2*eps1, 0.25, 449.5, 11/60, 266.3) = -7/12; lambda = -7/12/1.5 = -0.3889
    assert r.lambda0 == pytest.approx(-7 / 12)
    assert r.decay_rate == pytest.approx(-7 / 18)
    assert not r.feasible
    assert r.failing_names == ("eps1",)
    assert r.failing[0].startswith("eps1 = alpha*(3/2 - 2L^2 - 2L^3/EI) = -0.2917 < 0: the -2*alpha*L^2 term")
    assert "exceeds 3/2*alpha" in r.failing[0]


@pytest.mark.parametrize(
    "alpha, lam0, lam",
    [
        # alpha = 0.25: eps1 = 0.25*(1.5 - 1) = 0.125, eps4 = 0.25*(60 - 30 - 3) = 6.75,
        # lambda0 = min(0.25, 0.25, 562, 2*6.75/60 = 0.225, 266) = 0.225, lambda = 0.225/1.25 = 0.180
        (0.25, 0.225, 0.180),
        # alpha = 0.5: eps4 = 13.5, lambda0 = min(0.5, 0.5, 524, 0.45, 266) = 0.45, lambda = 0.45/1.5 = 0.300
        (0.5, 0.45, 0.300),
        # alpha = 0.9: eps4 = 24.3, lambda0 = min(0.9, 0.9, 463, 0.81, 265) = 0.81, lambda = 0.81/1.9 = 0.42632
        (0.9, 0.81, 0.81 / 1.9),
    ],
)
def test_corrected_variant_by_hand(alpha, lam0, lam):
    r = conditions(PAPER, **GAINS, alpha=alpha, variant="corrected")
    assert (r.delta1, r.delta2) == (0.5, 1.0)  # 1/(2L^2), 1
    assert r.eps1 == pytest.approx(alpha * (1.5 - 2 * 0.5))
    assert r.eps3 == pytest.approx(30 - 0.1 * alpha - alpha * 30 / 4)
    assert r.eps4 == pytest.approx(alpha * (60 - 30 - 2 * 3 * 0.5))
    eta1, eta2 = 0.5 * alpha * 0.21, 3 * (1 - alpha / 2)
    assert r.eta0 == pytest.approx(eta1 * eta2 / (eta2 - eta1))
    assert r.alpha1 == pytest.approx(alpha)  # alpha*max(1, 0.14, 0.0087, 1)
    assert r.lambda0 == pytest.approx(lam0)
    assert r.decay_rate == pytest.approx(lam, abs=5e-4)
    assert r.feasible and r.failing == ()


def test_typed_in_rounding_of_corrected_rates():
    assert round(conditions(PAPER, **GAINS, alpha=0.25, variant="corrected").decay_rate, 3) == 0.180
    assert round(conditions(PAPER, **GAINS, alpha=0.5, variant="corrected").decay_rate, 3) == 0.300


# ------------------------------------------------------------------------------------------------
# printed set: infeasible for Table 1 at every alpha; feasible for a shorter arm
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("alpha", np.linspace(1e-4, 0.4999, 97))
def test_printed_set_infeasible_for_table1_everywhere(alpha):
    r = conditions(PAPER, **GAINS, alpha=alpha, variant="paper")
    assert not r.feasible
    assert r.failing_names == ("eps1",)
    assert r.eps1 / alpha == pytest.approx(1.5 - 2 - 2 / 3)  # -7/6, independent of alpha


@given(st.floats(min_value=1e-9, max_value=0.5, exclude_max=True))
def test_printed_set_infeasible_hypothesis(alpha):
    r = conditions(PAPER, **GAINS, alpha=alpha, variant="paper")
    assert not r.feasible and "eps1" in r.failing_names


def test_printed_set_feasible_alpha_is_empty_and_names_eps1():
    fa = feasible_alpha(PAPER, **GAINS, variant="paper")
    assert not fa.feasible and fa.intervals == ()
    assert fa.binding == "eps1"
    assert fa.alpha_max == pytest.approx(0.5)  # 1/max(2L, 2 rho L^3/EI, ..., 2)
    # every other condition holds on the whole of (0, 0.5) (docs/lyapunov.md §5)
    for name in CHECKS:
        if name != "eps1":
            assert _flat(fa.per_condition[name]) == pytest.approx([0.0, 0.5])
    assert fa.per_condition["eps1"] == ()
    assert "-2*alpha*L^2" in fa.reason


def test_short_arm_makes_printed_set_feasible():
    p = PAPER.with_(L=0.6)
    # eps1/alpha = 1.5 - 2*0.36 - 2*0.216/3 = 1.5 - 0.72 - 0.144 = 0.636
    r = conditions(p, **GAINS, alpha=0.25, variant="paper")
    assert r.eps1 == pytest.approx(0.25 * 0.636)
    assert r.eps4 == pytest.approx(0.25 * (60 - 30 - 2 * 3 * 0.6 - 2 * 0.36))  # 0.25*25.68
    assert r.feasible
    fa = feasible_alpha(p, **GAINS, variant="paper")
    assert _flat(fa.intervals) == pytest.approx([0.0, 0.5])  # alpha_max = 1/max(1.2, ..., 2) = 0.5
    assert fa.limited_by == ("alpha1<1",)


def test_critical_length_of_printed_eps1():
    # 3/2 - 2L^2 - 2L^3/EI = 0 at L = 0.7723 (docs/lyapunov.md §5: L < 0.7723 m)
    lo, hi = PAPER.with_(L=0.772), PAPER.with_(L=0.773)
    assert feasible_alpha(lo, **GAINS, variant="paper").feasible
    assert feasible_alpha(hi, **GAINS, variant="paper").binding == "eps1"


# ------------------------------------------------------------------------------------------------
# corrected set and the alpha intervals
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("alpha", np.linspace(1e-4, 0.9999, 51))
def test_corrected_set_feasible_on_unit_interval(alpha):
    assert conditions(PAPER, **GAINS, alpha=alpha, variant="corrected").feasible


def test_corrected_feasible_alpha_is_unit_interval():
    fa = feasible_alpha(PAPER, **GAINS, variant="corrected")
    assert _flat(fa.intervals) == pytest.approx([0.0, 1.0], abs=1e-14)
    assert fa.limited_by == ("alpha1<1",)
    assert not conditions(PAPER, **GAINS, alpha=1.0, variant="corrected").feasible


def test_feasible_alpha_endpoint_from_eps3_matches_closed_form():
    # eps3 = kd - alpha*(Im + kd/(4 delta2)) > 0  <=>  alpha < 30/(0.1 + 30/0.2) = 0.1998668
    fa = feasible_alpha(PAPER, **GAINS, variant="corrected", delta2=0.05)
    assert fa.intervals[0][1] == pytest.approx(30 / (0.1 + 150), rel=1e-13)
    assert fa.limited_by == ("eps3",)


def test_feasible_alpha_endpoint_from_eps5_matches_quadratic_root():
    # eps5 > 0 <=> k (eta2 - eta1) > eta1 eta2 with eta1 = a alpha, eta2 = EI - b alpha:
    # a b alpha^2 - (a EI + k (a + b)) alpha + k EI > 0, smaller root
    k, d1 = 0.05, 0.5
    a, b, EI = 0.5 * 0.21, 3 / (4 * d1), 3.0
    A, B, C = a * b, -(a * EI + k * (a + b)), k * EI
    root = (-B - math.sqrt(B * B - 4 * A * C)) / (2 * A)
    fa = feasible_alpha(PAPER, 60, 30, k, variant="corrected", delta1=d1)
    assert fa.intervals[0][1] == pytest.approx(root, rel=1e-12)
    assert fa.limited_by == ("eps5",)
    r = conditions(PAPER, 60, 30, k, root * (1 + 1e-9), "corrected", d1)
    assert r.failing_names == ("eps5",) and "the -eta0 term" in r.failing[0]


params = st.builds(
    Manipulator,
    EI=st.floats(0.3, 50),
    rho=st.floats(0.02, 5),
    L=st.floats(0.2, 3),
    Im=st.floats(0, 2),
    m=st.floats(0, 2),
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    p=params,
    kp=st.floats(0.5, 300),
    kd=st.floats(0.1, 100),
    k=st.floats(0.01, 100),
    variant=st.sampled_from(["paper", "corrected"]),
    d1=st.floats(0.05, 2),
    d2=st.floats(0.05, 5),
    u=st.floats(0.001, 1.3),
)
def test_feasible_alpha_agrees_with_conditions(p, kp, kd, k, variant, d1, d2, u):
    deltas = (d1 / p.L**2, d2) if variant == "corrected" else (None, 1.0)
    fa = feasible_alpha(p, kp, kd, k, variant, *deltas)
    alpha = u * fa.alpha_max
    ends = [e for iv in fa.intervals for e in iv] + [e for s in fa.per_condition.values() for iv in s for e in iv]
    if any(abs(alpha - e) <= 1e-7 * fa.alpha_max for e in ends):
        return
    r = conditions(p, kp, kd, k, alpha, variant, *deltas)
    assert r.feasible == fa.contains(alpha)
    if u < 1:
        for name in CHECKS:
            inside = any(lo < alpha < hi for lo, hi in fa.per_condition[name])
            assert inside == (name not in r.failing_names), name


# ------------------------------------------------------------------------------------------------
# best decay against brute-force grids written here
# ------------------------------------------------------------------------------------------------
def _grid_decay(p, kp, kd, k, alpha, d1, d2):
    """Corrected-variant lambda, typed in again from docs/lyapunov.md §2 (corrected); nan where not certified."""
    EI, rho, L, Im, m = p.EI, p.rho, p.L, p.Im, p.m
    e1 = alpha * (1.5 - 2 * d1 * L**2)
    e2 = 0.5 * alpha
    e3 = kd - alpha * Im - alpha * kd / (4 * d2)
    e4 = alpha * (kp - kd * d2 - 2 * EI * L * d1)
    h1, h2 = 0.5 * alpha * rho * L, EI * (1 - alpha * L / (4 * d1))
    with np.errstate(divide="ignore", invalid="ignore"):
        e5 = k - h1 * h2 / (h2 - h1)
        a1 = alpha * max(L, 2 * rho * L**3 / EI, (Im + 2 * rho * L**2) / kp, 1.0)
        lam0 = np.minimum.reduce(np.broadcast_arrays(2 * e1, 2 * e2, 2 * e3 / Im, 2 * e4 / kp, 2 * e5 / m))
        ok = (e1 > 0) & (e3 > 0) & (e4 > 0) & (h2 > h1) & (e5 > 0) & (a1 < 1)
        return np.where(ok, lam0 / (1 + a1), np.nan)


@pytest.mark.parametrize(
    "p, gains",
    [
        (PAPER, GAINS),
        (PAPER.with_(Im=5.0), dict(kp=60.0, kd=2.0, k=20.0)),  # eps3 binds: interior optimum alpha = 0.25
    ],
)
def test_best_decay_alpha_matches_grid(p, gains):
    best = best_decay(p, **gains)
    alpha = np.linspace(1e-5, 1 - 1e-3, 200001) / max(p.L, 1.0)  # alpha1 <= 0.999 as in best_decay
    lam = _grid_decay(p, gains["kp"], gains["kd"], gains["k"], alpha, 0.5 / p.L**2, 1.0)
    assert best.feasible
    assert best.decay_rate == pytest.approx(np.nanmax(lam), abs=1e-3)
    assert best.alpha == pytest.approx(alpha[np.nanargmax(lam)], abs=2e-3)
    assert best.report.feasible and best.report.decay_rate == best.decay_rate


def test_best_decay_alpha_table1_values():
    best = best_decay(PAPER, **GAINS)
    # lambda = 0.9 alpha/(1 + alpha) (eps4 binds), increasing: alpha = 0.999, lambda = 0.449775
    assert best.decay_rate == pytest.approx(0.9 * 0.999 / 1.999, rel=1e-6)
    assert set(best.active) == {"eps4", "alpha1<1"}
    interior = best_decay(PAPER.with_(Im=5.0), 60, 2, 20)
    # 2 eps3/Im = 0.4 (2 - 5.5 alpha) = alpha at alpha = 0.25: lambda = 0.25/1.25 = 0.2
    assert interior.decay_rate == pytest.approx(0.2, rel=1e-6)
    assert interior.alpha == pytest.approx(0.25, rel=1e-6)
    assert set(interior.active) == {"eps1", "eps2", "eps3"}  # 2 eps1 = alpha*(3 - 4*0.5) = 2 eps2


def test_best_decay_alpha_deltas_matches_grid():
    best = best_decay(PAPER, **GAINS, free=("alpha", "delta1", "delta2"))
    A, D1, D2 = np.meshgrid(
        np.linspace(0.002, 0.999, 300),
        np.linspace(0.2, 0.74, 109),
        np.geomspace(0.1, 4, 110),
        indexing="ij",
        sparse=True,
    )
    lam = _grid_decay(PAPER, 60, 30, 20, A, D1, D2)
    assert best.feasible
    assert best.decay_rate == pytest.approx(np.nanmax(lam), abs=1e-3)
    # lambda0 <= 2 eps2 = alpha and alpha3 >= 1 + alpha: lambda <= alpha/(1+alpha) = 0.49975 at 0.999
    assert best.decay_rate == pytest.approx(0.999 / 1.999, rel=1e-6)
    assert {"eps2", "alpha1<1"} <= set(best.active)


def test_best_certified_rate_is_a_supremum_of_one_half():
    sup = best_decay(PAPER, **GAINS, free=("alpha", "delta1", "delta2"), alpha1_margin=1e-9)
    assert sup.decay_rate == pytest.approx(0.5, abs=1e-6)
    assert sup.alpha == pytest.approx(1.0, abs=1e-6)  # alpha -> alpha_max = 1, not 0.99
    # the point (alpha 0.99, delta1 = delta2 = 0.5) of docs/lyapunov.md §5: lambda = 0.99/1.99 = 0.4975
    r = conditions(PAPER, **GAINS, alpha=0.99, variant="corrected", delta1=0.5, delta2=0.5)
    assert r.decay_rate == pytest.approx(0.99 / 1.99)


def test_best_decay_with_free_gain_respects_bounds():
    fixed = best_decay(PAPER, 60, 45, 20)
    free = best_decay(PAPER, 60, 45, 20, free=("alpha", "kp"), bounds={"kp": (1, 200)})
    assert free.feasible and 1 <= free.kp <= 200
    assert free.decay_rate >= fixed.decay_rate - 1e-9
    assert free.decay_rate == pytest.approx(0.999 / 1.999, rel=1e-5)  # eps4 no longer binds


def test_best_decay_paper_table1_is_infeasible_not_an_exception():
    res = best_decay(PAPER, **GAINS, variant="paper")
    assert not res.feasible and res.decay_rate is None
    assert res.binding == "eps1"
    assert res.report.alpha == pytest.approx(0.25)  # alpha_max/2: the paper's alpha3 = 1.5
    json.loads(res.to_json())


def test_best_decay_short_arm_paper():
    res = best_decay(PAPER.with_(L=0.6), **GAINS, variant="paper")
    # eps4 binds: 2 eps4/kp = 2*25.68/60 alpha = 0.856 alpha; alpha1 = 2 alpha; alpha -> 0.4995
    assert res.decay_rate == pytest.approx(0.856 * 0.4995 / 1.999, rel=1e-5)


def test_best_decay_is_the_same_for_every_large_gain_it_accepts_and_refuses_larger_ones():
    """Kp -> infinity leaves the corrected set's optimum at 0.4997 (kd, k of Table 1); up to
    MAX_GAIN the optimizer finds it, beyond it (kp = 1e25 gave 1e-9) best_decay refuses.
    """
    ref = best_decay(PAPER, 1e6, 30.0, 20.0).decay_rate
    assert ref == pytest.approx(0.49975, abs=1e-4)
    assert best_decay(PAPER, MAX_GAIN, 30.0, 20.0).decay_rate == pytest.approx(ref, rel=1e-9)
    with pytest.raises(ValueError, match="kp = 1e\\+25 exceeds MAX_GAIN"):
        best_decay(PAPER, 1e25, 30.0, 20.0)
    with pytest.raises(ValueError, match="upper bound of the free k = 1e\\+20"):
        best_decay(PAPER, **GAINS, free=("alpha", "k"), bounds={"k": (1.0, 1e20)})
    assert isinstance(conditions(PAPER, 1e25, 30.0, 20.0, alpha=0.25), ConditionReport)  # any finite gain


# ------------------------------------------------------------------------------------------------
# input validation
# ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(kp=-1.0), "kp"),
        (dict(kp=0.0), "kp"),
        (dict(kd=float("nan")), "kd"),
        (dict(k=float("inf")), "k"),
        (dict(alpha=0.0), "alpha"),
        (dict(alpha=-0.25), "alpha"),
        (dict(alpha=float("nan")), "alpha"),
    ],
)
def test_bad_input_raises_value_error(kwargs, name):
    args = dict(GAINS, alpha=0.25) | kwargs
    with pytest.raises(ValueError, match=name):
        conditions(PAPER, **args)
    gains = {g: args[g] for g in GAINS}
    if "alpha" not in kwargs:
        with pytest.raises(ValueError, match=name):
            feasible_alpha(PAPER, **gains)
        with pytest.raises(ValueError, match=name):
            best_decay(PAPER, **gains)


def test_bad_parameters_and_options_raise():
    with pytest.raises(ValueError, match="EI"):
        Manipulator(EI=-3, rho=0.21, L=1, Im=0.1, m=0.15)
    with pytest.raises(ValueError, match="L"):
        PAPER.with_(L=float("nan"))
    with pytest.raises(ValueError, match="delta1"):
        conditions(PAPER, **GAINS, alpha=0.25, variant="corrected", delta1=0.0)
    with pytest.raises(ValueError, match="delta1"):
        conditions(PAPER, **GAINS, alpha=0.25, variant="paper", delta1=0.3)
    with pytest.raises(ValueError, match="variant"):
        conditions(PAPER, **GAINS, alpha=0.25, variant="printed")
    with pytest.raises(ValueError, match="delta"):
        best_decay(PAPER, **GAINS, variant="paper", free=("alpha", "delta1"))
    with pytest.raises(ValueError, match="free"):
        best_decay(PAPER, **GAINS, free=("beta",))
    with pytest.raises(ValueError, match="kp"):
        best_decay(PAPER, **GAINS, free=("alpha", "kp"), bounds={"kp": (200, 1)})
    with pytest.raises(ValueError, match="kp_range"):
        region_plot(PAPER, (0, 100), (1, 50), 20)


# ------------------------------------------------------------------------------------------------
# serialization and printing
# ------------------------------------------------------------------------------------------------
def _strict_loads(s):
    def no_constant(tok):
        raise AssertionError(f"non-standard JSON token {tok}")

    return json.loads(s, parse_constant=no_constant)


def test_json_round_trip():
    r = conditions(PAPER, **GAINS, alpha=0.25, variant="paper")
    d = _strict_loads(r.to_json())
    assert d["eps1"] == pytest.approx(-0.291667, abs=1e-6) and d["feasible"] is False
    assert ConditionReport.from_json(r.to_json()) == r


def test_json_of_infinite_eta0_has_no_nan_tokens():
    # delta1 = 0.01: eta2 = 3*(1 - 0.5/0.04) < 0 < eta1, so eta0 = inf and eps5 = -inf
    r = conditions(PAPER, **GAINS, alpha=0.5, variant="corrected", delta1=0.01)
    assert r.eta0 == math.inf and "eta2>eta1" in r.failing_names and "eps5" in r.failing_names
    d = _strict_loads(r.to_json())
    assert d["eta0"] == "inf" and d["eps5"] == "-inf"
    assert ConditionReport.from_json(r.to_json()) == r


def test_report_prints_a_table():
    text = str(conditions(PAPER, **GAINS, alpha=0.25, variant="paper"))
    assert "eps1" in text and "FAIL" in text and "-0.29167" in text and "NOT certified" in text
    text = str(conditions(PAPER, **GAINS, alpha=0.25, variant="corrected"))
    assert "certified: H(t) <= H(0) exp(-0.18 t)" in text


# ------------------------------------------------------------------------------------------------
# command line
# ------------------------------------------------------------------------------------------------
def _run(argv):
    parser = add_cli_arguments(argparse.ArgumentParser(prog="flexmodal lyapunov"))
    return run_cli(parser.parse_args(argv))


def test_cli_default_checks_paper_and_fails(capsys):
    assert _run([]) == 1
    out = capsys.readouterr().out
    assert "paper variant: NOT certified" in out and "eps1" in out
    assert "corrected" in out and "0.44977" in out  # printed beside it


@pytest.mark.parametrize(
    "argv",
    [["--variant", "corrected"], ["--variant", "corrected", "--alpha", "0.25"], ["--variant", "paper", "--L", "0.6"]],
)
def test_cli_feasible_returns_0(argv, capsys):
    assert _run(argv) == 0
    assert "certified" in capsys.readouterr().out


@pytest.mark.parametrize(
    "argv, name",
    [
        (["--kp", "-1"], "kp"),
        (["--kd", "nan"], "kd"),
        (["--k", "0"], "k"),
        (["--alpha", "0"], "alpha"),
        (["--EI", "-3"], "EI"),
        (["--variant", "paper", "--delta1", "0.3"], "delta1"),
    ],
)
def test_cli_bad_input_returns_2(argv, name, capsys):
    assert _run(argv) == 2
    err = capsys.readouterr().err
    assert "error" in err and name in err


def test_cli_json(capsys):
    assert _run(["--alpha", "0.25", "--json"]) == 1
    d = _strict_loads(capsys.readouterr().out)
    assert set(d) == {"paper", "corrected"}
    assert d["corrected"]["decay_rate"] == pytest.approx(0.18)
    assert d["paper"]["failing_names"] == ["eps1"]


def test_cli_parses_gains_and_plant_parameters():
    args = build_parser().parse_args(["lyapunov", "--kp", "10", "--EI", "2"])
    assert args.kp == 10.0 and args.EI == 2.0


# ------------------------------------------------------------------------------------------------
# figure and study
# ------------------------------------------------------------------------------------------------
def test_region_plot_returns_figure_and_saves_png(tmp_path):
    fig = region_plot(PAPER, (1, 120), (1, 60), 20, n=20)
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert "certified decay rate λ [1/s]" in labels and "kd [N·m·s/rad]" in labels
    assert fig.axes[0].get_xlabel() == "kp [N·m/rad]"
    assert any("Table 1" in t.get_text() for t in fig.axes[0].get_legend().get_texts())
    out = tmp_path / "region.png"
    fig.savefig(out)
    assert out.stat().st_size > 10_000
    fig = region_plot(PAPER, (1, 120), (1, 60), 20, variant="paper", n=10)  # all infeasible: no colorbar
    assert len(fig.axes) == 1 and "eps1" in " ".join(t.get_text() for t in fig.axes[0].texts)


def test_study_script(tmp_path):
    spec = importlib.util.spec_from_file_location("lyapunov_gains", ROOT / "studies" / "lyapunov_gains.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    numbers = mod.main(quick=True, out=tmp_path)
    assert numbers["paper_binding"] == "eps1"
    assert numbers["corrected_lambda"][0.25] == pytest.approx(0.18)
    assert numbers["sup_corrected"] == pytest.approx(0.5, abs=1e-6)
    assert numbers["critical_length_printed"] == pytest.approx(0.7723, abs=1e-4)
    assert (tmp_path / "lyapunov_region.png").exists()
    blob = _strict_loads((tmp_path / "lyapunov_table1.json").read_text())
    assert blob["reports"]["paper@0.25"]["failing_names"] == ["eps1"]


def test_package_exports_and_module_of_each_name():
    """The public names of flexmodal.lyapunov (a contract) and the module of the package that implements each."""
    import flexmodal.lyapunov as lyap

    where = {
        "conditions": ("VARIANTS", "CHECKS", "FREE", "ALPHA1_MARGIN", "ConditionReport", "conditions", "compare_table"),
        "alpha": ("FeasibleAlpha", "feasible_alpha"),
        "optimize": ("DecayOptimum", "best_decay", "default_bounds"),
        "functional": ("Functional", "functional", "EnergyBalance", "energy_balance"),
        "verify": ("DECAY_FLOOR", "DecayCheck", "verify_decay", "PTermDrift", "p_term_drift"),
        "region": ("region_plot",),
    }
    assert sorted(lyap.__all__) == sorted(n for names in where.values() for n in names)
    for module, names in where.items():
        for name in names:
            obj = getattr(lyap, name)
            if callable(obj):
                assert obj.__module__ == f"flexmodal.lyapunov.{module}", name


def test_a_condition_on_its_boundary_fails_alike_in_both_functions():
    """eps1 = alpha (3/2 - 2 delta1 L^2) is exactly 0 at delta1 L^2 = 3/4 for every alpha: the
    rounding of 2*(0.75/L^2)*L^2 no longer decides its sign (found by the property test above with
    L = 2.5, Im = m = 0).
    """
    p = Manipulator(EI=1.0, rho=1.0, L=2.5, Im=0.0, m=0.0)
    fa = feasible_alpha(p, 1.0, 1.0, 1.0, "corrected", 0.75 / p.L**2, 0.25)
    assert fa.per_condition["eps1"] == ()
    for u in (0.05, 0.1875, 0.5, 0.9):
        r = conditions(p, 1.0, 1.0, 1.0, u * fa.alpha_max, "corrected", 0.75 / p.L**2, 0.25)
        assert r.eps1 == 0.0 and "eps1" in r.failing_names and not r.feasible
