"""Manipulator: validation of every field, derived constants of Table 1."""

import math

import pytest

from flexmodal.params import PAPER, Manipulator

FIELDS = ("EI", "rho", "L", "Im", "m")
STRICTLY_POSITIVE = ("EI", "rho", "L")  # zero is not allowed
NON_NEGATIVE = ("Im", "m")  # zero is a valid limit case


def test_paper_values():
    assert (PAPER.EI, PAPER.rho, PAPER.L, PAPER.Im, PAPER.m) == (3.0, 0.21, 1.0, 0.1, 0.15)


def test_derived_constants_table1():
    # typed in from docs/model.md §3 (rounded there to the digits shown, hence abs = half an ulp of print)
    assert PAPER.omega0 == pytest.approx(3.77964, abs=5e-6)
    assert PAPER.mass_ratio == pytest.approx(0.714286, abs=5e-7)
    assert PAPER.inertia_ratio == pytest.approx(0.476190, abs=5e-7)
    assert PAPER.J == pytest.approx(0.32, rel=1e-12)
    assert PAPER.wave_speed == pytest.approx(3.780, rel=1e-3)


@pytest.mark.parametrize("name", FIELDS)
@pytest.mark.parametrize("bad", [-1.0, -1e-300, math.nan, math.inf, -math.inf, "abc", None, [1.0]])
def test_invalid_field_raises_naming_it(name, bad):
    kwargs = PAPER.to_dict()
    kwargs[name] = bad
    with pytest.raises(ValueError, match=rf"^{name} must be"):
        Manipulator(**kwargs)


@pytest.mark.parametrize("name", STRICTLY_POSITIVE)
def test_zero_not_allowed(name):
    with pytest.raises(ValueError, match=rf"^{name} must be > 0"):
        PAPER.with_(**{name: 0.0})


@pytest.mark.parametrize("name", NON_NEGATIVE)
def test_zero_allowed(name):
    assert getattr(PAPER.with_(**{name: 0}), name) == 0.0


def test_with_revalidates_and_is_a_copy():
    p = PAPER.with_(m=0.5)
    assert p.m == 0.5 and PAPER.m == 0.15
    with pytest.raises(ValueError, match=r"^rho must be"):
        PAPER.with_(rho=-2)


def test_frozen_and_float():
    p = Manipulator(EI=3, rho=1, L=2, Im=0, m=0)
    assert all(isinstance(getattr(p, f), float) for f in FIELDS)
    with pytest.raises(AttributeError):
        p.EI = 4.0


def test_non_numeric_types_rejected():
    """Strings and booleans are not parameters, even when float() would accept them.

    Currently fails (reported): check_finite calls float(value), so "3.0" -> 3.0 and True -> 1.0.
    """
    accepted = []
    for name in FIELDS:
        for bad in ("3.0", True):
            kwargs = PAPER.to_dict()
            kwargs[name] = bad
            try:
                Manipulator(**kwargs)
                accepted.append(f"{name}={bad!r}")
            except ValueError as exc:
                assert str(exc).startswith(name)
    assert not accepted, "accepted as parameters: " + ", ".join(accepted)
