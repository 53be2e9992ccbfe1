"""Strict inputs and size limits of the PDE model's analyses (docs/model.md §6) and of flexmodal.lti.

Every bad argument is refused before any work, with a message naming the user's argument (never an
internal one, e.g. of the finite-element model built for starting guesses); every size whose cost
grows steeply has a limit stated with its cost.
"""

import math
import time

import numpy as np
import pytest

import flexmodal as fm
from flexmodal import lti
from flexmodal.analysis import closed_loop_poles, exact_tip_zeros
from flexmodal.controllers import BoundaryPD, JointPD
from flexmodal.pde import transcendental as tr

P = fm.PAPER
PDE = fm.pde_model(P)
FEM = fm.fem_model(P, 8)


# --- frequencies ----------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("omega", "exc", "match"),
    [
        (math.inf, ValueError, r"omega must be finite; entry 0 is inf"),
        (math.nan, ValueError, r"omega must be finite; entry 0 is nan"),
        ([1.0, -math.inf], ValueError, r"omega must be finite; entry 1 is -inf"),
        (1 + 1j, TypeError, r"omega must be real frequencies .*complex.*sigma"),
        (np.array([1.0 + 0.5j, 2.0]), TypeError, r"omega must be real frequencies .*complex"),
        (np.ones((2, 2)), ValueError, r"omega must be a scalar or a 1-D array, got shape \(2, 2\)"),
        ([], ValueError, r"omega is empty"),
        ("fast", TypeError, r"omega must be real frequencies"),
        (None, TypeError, r"omega must be real frequencies"),
        (True, TypeError, r"omega must be real frequencies"),
        ([1.0, None], TypeError, r"omega must be real frequencies"),
    ],
)
@pytest.mark.parametrize("model", ["pde", "fem"])
def test_bad_frequencies_are_refused(model, omega, exc, match):
    with pytest.raises(exc, match=match):
        if model == "pde":
            PDE.frequency_response(omega, ["tau"], ["theta"])
        else:
            lti.frequency_response(FEM, omega, ["tau"], ["theta"])


def test_good_frequencies():
    for w in (3.0, np.float32(3.0), 3, [3.0], np.array([3.0]), (-3.0, 3.0)):
        H = PDE.frequency_response(w, ["tau"], ["theta"])
        assert H.shape[:2] == (1, 1) and np.all(np.isfinite(H))
    H = PDE.frequency_response([-3.0, 3.0], ["tau"], ["theta"])
    np.testing.assert_allclose(H[0, 0, 0], np.conj(H[0, 0, 1]), rtol=1e-15)  # H(-j w) = conj H(j w)
    with pytest.raises(ValueError, match="sigma must be finite"):
        PDE.frequency_response([1.0], sigma=math.nan)
    with pytest.raises(ValueError, match="s = 0 is the rigid body's pole"):
        PDE.frequency_response([0.0, 1.0])


def test_a_state_space_response_at_a_pole_is_refused():
    """The rigid body's pole s = 0 of every model is refused: no silent inf/NaN."""
    with pytest.raises(ValueError, match=r"not finite at omega\[1\] = 0.0 rad/s .*pole of the model"):
        lti.frequency_response(FEM, [1.0, 0.0], ["tau"], ["theta"])
    assert np.all(np.isfinite(lti.frequency_response(FEM, [0.0], ["tau"], ["theta"], sigma=0.1)))


def test_long_frequency_grids_are_evaluated_in_blocks():
    w = np.linspace(1.0, 1e3, 3 * tr._BLOCK + 5)
    H = PDE.frequency_response(w, ["tau", "F"], ["theta", "lL"])
    k = [0, tr._BLOCK - 1, tr._BLOCK, 2 * tr._BLOCK + 7, w.size - 1]
    np.testing.assert_array_equal(H[..., k], PDE.frequency_response(w[k], ["tau", "F"], ["theta", "lL"]))


# --- signal names ---------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "exc", "match"),
    [
        (dict(inputs="torque"), ValueError, r"unknown input 'torque' in inputs"),
        (dict(inputs=["tau", "tau"]), ValueError, r"inputs names 'tau' more than once"),
        (dict(inputs=[]), ValueError, r"inputs is empty"),
        (dict(inputs=[1]), TypeError, r"inputs must hold input names"),
        (dict(outputs=["tip"]), KeyError, r"model 'pde' has no measurement 'tip' \(in outputs\)"),
        (dict(outputs=[]), ValueError, r"outputs is empty"),
    ],
)
def test_bad_channel_names(kwargs, exc, match):
    with pytest.raises(exc, match=match):
        PDE.frequency_response([1.0], **kwargs)


def test_bad_zero_channels():
    with pytest.raises(ValueError, match=r"unknown input 'torque' in input"):
        PDE.transmission_zeros("torque", "theta", 2)
    with pytest.raises(KeyError, match=r"no measurement 'tip' \(in output\)"):
        PDE.transmission_zeros("tau", "tip", 2)
    with pytest.raises(ValueError, match=r"input must be one name"):
        PDE.transmission_zeros(("tau", "F"), "theta", 2)


# --- size limits ----------------------------------------------------------------------------------
def _refused_fast(func, match):
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=match) as info:
        func()
    assert time.perf_counter() - t0 < 2.0  # refused before any work (n = 5000 used to run for hours)
    assert "n_elements" not in str(info.value) and "fem:" not in str(info.value)
    return str(info.value)


def test_zeros_size_limit():
    msg = _refused_fast(lambda: PDE.transmission_zeros("tau", "lL", n=5000), r"n = 5000 exceeds the limit 400")
    assert "about 2 s" in msg
    _refused_fast(lambda: PDE.poles_zeros("tau", "theta", n=401), r"n = 401 exceeds the limit 400")


def test_zeros_at_the_limit_are_all_resolved():
    """MAX_ZEROS zeros of tau -> lL, the channel nearest to what double precision resolves (its real
    zeros need e^(-lambda/sqrt 2)): all 400 equal the closed form tan y = -tanh y.
    """
    z = PDE.transmission_zeros("tau", "lL", tr.MAX_ZEROS)
    ref = exact_tip_zeros(P, tr.MAX_ZEROS // 2)
    np.testing.assert_allclose(np.sort(np.abs(z.real))[::2], ref, rtol=1e-12)
    assert np.all(np.abs(z.imag) <= 1e-12 * np.abs(z))


def test_closed_loop_size_limit():
    """The FE starting guess of n = 1500 would have 1500 elements (a 6000-state eigenproblem, then
    3000 and 6000 elements: the last one refused under the FE's own name n_elements).
    """
    msg = _refused_fast(lambda: PDE.closed_loop_poles(BoundaryPD(), n=1500), r"n = 1500 exceeds the limit 400")
    assert "about 4 s" in msg
    _refused_fast(lambda: closed_loop_poles(PDE, BoundaryPD(), n=401), r"n = 401 exceeds the limit 400")


@pytest.mark.parametrize("radius", [0.0, -1.0, math.nan, math.inf, 1e12])
def test_count_radius_is_checked(radius):
    with pytest.raises(ValueError, match="radius"):
        PDE.count_poles(BoundaryPD(), radius)


def test_count_at_the_largest_radius():
    """Near the limit (|lambda| = 2000), between two open-loop frequencies: the rigid pair and two
    eigenvalues per elastic mode below (a hub law moves the high modes little).
    """
    r_max = tr.MAX_COUNT_LAMBDA**2 * P.omega0
    w = fm.exact_frequencies(P, 700)
    k = int(np.searchsorted(w, 0.99 * r_max))  # w[k-1] < 0.99 r_max <= w[k] < r_max
    R = float(np.sqrt(w[k - 1] * w[k]))
    assert R < r_max and k > 600
    assert PDE.count_poles(JointPD(), R) == 2 + 2 * k


@pytest.mark.parametrize("n", [0, -3, 2.5, 4.0, "4", True])
def test_counts_are_checked(n):
    for func in (
        lambda: PDE.closed_loop_poles(BoundaryPD(), n=n),
        lambda: PDE.transmission_zeros("tau", "theta", n),
        lambda: PDE.poles(n),
        lambda: PDE.modal_form(n),
    ):
        with pytest.raises(ValueError, match="n must be an integer >= 1"):
            func()


def test_other_arguments_are_checked_before_any_work():
    with pytest.raises(TypeError, match=r"controller must be a flexmodal\.controllers\.Controller"):
        PDE.closed_loop_poles("BoundaryPD", n=4)
    with pytest.raises(ValueError, match="theta_d must be finite"):
        PDE.closed_loop_poles(BoundaryPD(), n=4, theta_d=math.inf)
    with pytest.raises(TypeError, match="pde_model needs a Manipulator"):
        fm.pde_model({"EI": 3.0})


# --- messages name the user's argument ------------------------------------------------------------
@pytest.mark.parametrize(
    "p",
    [P.with_(m=1e10 * P.rho * P.L), P.with_(rho=1e-12), P.with_(EI=1e12)],
    ids=["heavy payload", "massless beam", "stiff beam"],
)
def test_fe_starting_guesses_never_surface(p):
    """The tip-rate law's fold needs the FE flux shear's feedthrough, which vanishes for these
    ratios; the analyses used to fail with "controller LinearLaw reads ['lxxx_L_t'], which model
    'fem:16' does not measure". The FE model is a starting guess only: the PDE answers.
    """
    pde = fm.pde_model(p)
    lam = pde.closed_loop_poles(BoundaryPD(), n=6)
    R = float(np.sqrt(np.abs(lam[-1]) * np.abs(pde.closed_loop_poles(BoundaryPD(), n=8)[-1])))
    assert lam.size == 6 and pde.count_poles(BoundaryPD(), R) >= 6


# --- not a state-space model ----------------------------------------------------------------------
def test_the_pde_has_no_state_space_methods():
    for name in ("first_order", "statespace", "M", "n_dof"):
        assert not hasattr(PDE, name), name
    with pytest.raises(TypeError, match="is the PDE itself"):  # params.check_model names it
        lti.frequency_response(PDE, [1.0])


# --- (A, B, C, D) tuples ----------------------------------------------------------------------------
def test_matrix_tuples_are_checked():
    A, B, C, D = lti.abcd(FEM, ["tau"], ["theta"])
    with pytest.raises(ValueError, match=r"system as a tuple must be \(A, B, C, D\), got 3"):
        lti.frequency_response((A, B, C), [1.0])
    with pytest.raises(ValueError, match=r"shapes .* must be n x n"):
        lti.frequency_response((A, B.T, C, D), [1.0])
    bad = A.copy()
    bad[0, 0] = math.nan
    with pytest.raises(ValueError, match="system's A must be finite"):
        lti.transmission_zeros(bad, B, C, D)
    with pytest.raises(ValueError, match=r"a tuple .* has none"):
        lti.frequency_response((A, B, C, D), [1.0], inputs=["tau"])
    np.testing.assert_allclose(
        lti.frequency_response((A, B, C, D), [1.0, 5.0]), lti.frequency_response(FEM, [1.0, 5.0], ["tau"], ["theta"])
    )
