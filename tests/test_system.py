"""SecondOrderSystem / FirstOrderSystem behaviour shared by every model: poles, names, energy."""

import control
import numpy as np
import pytest
import scipy.linalg as sla

from flexmodal import fd_model, fem_model
from flexmodal.params import PAPER
from flexmodal.pde.exact import exact_frequencies
from flexmodal.system import INPUTS, MEASUREMENTS

# (factory, discretization tolerance of the three lowest frequencies against the exact ones)
MODELS = {
    "fd:30": (lambda: fd_model(PAPER, 30), 1e-2),
    "fem:8": (lambda: fem_model(PAPER, 8), 1e-3),  # mode 3 at 8 elements: 4.2e-4
    "fem:8/element": (lambda: fem_model(PAPER, 8, tip_shear="element"), 1e-3),
}


@pytest.fixture(params=list(MODELS), ids=list(MODELS))
def model(request):
    factory, tol = MODELS[request.param]
    return factory(), tol


def test_statespace_poles(model):
    s, tol = model
    ss = s.statespace()
    poles = control.poles(ss)
    assert poles.size == 2 * s.n_dof
    scale = np.sqrt(np.abs(s.first_order().A).max())
    order = np.argsort(np.abs(poles))
    rigid, elastic = poles[order[:2]], poles[order[2:]]
    # rigid double pole at 0 (a Jordan block: allow sqrt(eps |A|))
    assert np.all(np.abs(rigid) < 1e-7 * scale)
    # the rest: purely imaginary pairs +- i omega
    assert np.all(np.abs(elastic.real) < 1e-10 * np.abs(elastic))
    up = np.sort(elastic.imag[elastic.imag > 0])
    down = np.sort(-elastic.imag[elastic.imag < 0])
    assert up.size == down.size == s.n_dof - 1
    np.testing.assert_allclose(up, down, rtol=1e-10)
    np.testing.assert_allclose(up, s.natural_frequencies(s.n_dof - 1), rtol=1e-9)
    np.testing.assert_allclose(up[:3], exact_frequencies(PAPER, 3), rtol=tol)
    np.testing.assert_allclose(np.sort(np.abs(s.poles())), np.sort(np.abs(poles)), rtol=1e-9, atol=1e-9)


def test_statespace_labels_and_subsets(model):
    s, _ = model
    ss = s.statespace()
    assert ss.input_labels == list(INPUTS) == ["tau", "F", "p1", "p2"]
    assert ss.output_labels == list(s.output_names)
    assert set(s.output_names) <= set(MEASUREMENTS)
    shear = s.outputs["lxxx_L"]
    balance = shear.ca is not None  # FEM "flux": payload force balance, no rate measurement
    expected = set(MEASUREMENTS) - ({"lxxx_L_t"} if balance else set())
    assert set(s.output_names) == expected
    sub = s.statespace(inputs=["F", "tau"], outputs=["lL", "theta", "lxxx_L"])
    assert sub.input_labels == ["F", "tau"] and sub.output_labels == ["lL", "theta", "lxxx_L"]
    fo = s.first_order()
    iu, iy = [1, 0], [fo.index("lL"), fo.index("theta"), fo.index("lxxx_L")]
    np.testing.assert_array_equal(sub.A, ss.A)
    np.testing.assert_array_equal(sub.B, ss.B[:, iu])
    np.testing.assert_array_equal(sub.C, ss.C[iy])
    np.testing.assert_array_equal(sub.D, ss.D[np.ix_(iy, iu)])
    # python-control indexes the labelled system by name
    assert ss["theta", "tau"].output_labels == ["theta"]
    with pytest.raises(ValueError, match="unknown input"):
        s.statespace(inputs=["torque"])
    with pytest.raises(KeyError, match="no measurement"):
        s.statespace(outputs=["tip"])


def test_input_matrix(model):
    s, _ = model
    theta, lL = s.outputs["theta"].cq, s.outputs["lL"].cq
    np.testing.assert_array_equal(s.B[:, INPUTS.index("tau")], theta)
    np.testing.assert_array_equal(s.B[:, INPUTS.index("p1")], theta)
    np.testing.assert_array_equal(s.B[:, INPUTS.index("F")], lL)
    np.testing.assert_array_equal(s.B[:, INPUTS.index("p2")], lL)
    assert lL @ np.eye(s.n_dof)[0] == PAPER.L  # l(L) = L theta + y(L)


# Evaluating q'Kq in double precision has a round-off floor of about 2e-18 * (w_max / w_1)^2
# relative (measured: fd:50 1.6e-11, fd:120 4.6e-10, fem:20 1.6e-11, fem:40 1.7e-10): the sizes
# below keep it under 1e-10, the tolerance asked of the model.
ENERGY_MODELS = {
    "fd:20": lambda: fd_model(PAPER, 20),
    "fd:50": lambda: fd_model(PAPER, 50),
    "fem:6": lambda: fem_model(PAPER, 6),
    "fem:20": lambda: fem_model(PAPER, 20),
}


@pytest.mark.parametrize("name", list(ENERGY_MODELS))
def test_energy_conserved_along_exact_modal_solution(name):
    """q(t) = theta-rigid motion at constant speed + sum_k Re(c_k v_k e^{i w_k t}), M q'' + K q = 0."""
    s = ENERGY_MODELS[name]()
    M, K = s.M.toarray(), s.K.toarray()
    lam, V = sla.eigh(K, M)
    w = np.sqrt(np.abs(lam[1:]))
    V = V[:, 1:]
    e_theta = np.eye(s.n_dof)[0]  # exact null vector of K: K[:, 0] == 0
    assert not np.any(K @ e_theta)
    # The true elastic eigenvectors are M-orthogonal to the rigid mode e_theta. eigh's vectors carry
    # a spurious e_theta component of size ~ eps * lambda_max / lambda_1 (1e-7 at 120 segments),
    # which would couple to the rigid motion (b t) in the kinetic energy: remove it. This only makes
    # the computed eigenvectors closer to the true ones (the residual check below confirms).
    V = V - np.outer(e_theta, (e_theta @ M @ V) / (e_theta @ M @ e_theta))
    ks = list(range(8)) + [len(w) - 1]  # the eight lowest elastic modes and the highest one
    rng = np.random.default_rng(7)
    c = (rng.standard_normal(len(ks)) + 1j * rng.standard_normal(len(ks))) / w[ks]  # comparable energies
    a, b = 0.2, 0.5  # rigid angle and rate
    t = np.linspace(0, 50 * 2 * np.pi / w[0], 3001)  # fifty periods of the slowest mode
    ph = np.exp(1j * np.outer(w[ks], t))  # (modes, t)
    q = np.real(V[:, ks] @ (c[:, None] * ph)) + np.outer(e_theta, a + b * t)
    qd = np.real(V[:, ks] @ ((1j * w[ks] * c)[:, None] * ph)) + np.outer(e_theta, b + 0 * t)
    qdd = np.real(V[:, ks] @ ((-(w[ks] ** 2) * c)[:, None] * ph))
    residual = M @ qdd + K @ q
    assert np.abs(residual).max() < 1e-8 * np.abs(K @ q).max()  # it is a solution
    E = s.energy(q, qd)
    assert E.shape == t.shape
    assert np.ptp(E) / E.mean() < 1e-10
    # the same energy in the first-order form x = (q, qd)
    fo = s.first_order()
    np.testing.assert_allclose(fo.energy(np.vstack([q[:, :5], qd[:, :5]])), E[:5], rtol=1e-12)


def test_energy_is_quadratic_form():
    s = fem_model(PAPER, 3)
    rng = np.random.default_rng(2)
    q, qd = rng.standard_normal(s.n_dof), rng.standard_normal(s.n_dof)
    M, K = s.M.toarray(), s.K.toarray()
    assert s.energy(q, qd) == pytest.approx(0.5 * qd @ M @ qd + 0.5 * q @ K @ q, rel=1e-13)
    # a rigid rotation at rate 1 carries the rigid-body energy J / 2
    e = np.eye(s.n_dof)[0]
    assert s.energy(0 * e, e) == pytest.approx(PAPER.J / 2, rel=1e-13)


@pytest.mark.parametrize(
    "factory", [lambda: fd_model(PAPER, 400), lambda: fem_model(PAPER, 200)], ids=["fd:400", "fem:200"]
)
def test_sparse_path_matches_dense(factory):
    s = factory()
    assert s.n_dof > 300  # natural_frequencies uses shift-invert eigsh here
    dense = np.sqrt(sla.eigh(s.K.toarray(), s.M.toarray(), eigvals_only=True)[1:7])
    # round-off floor: about eps * cond, i.e. up to ~5e-7 relative on mode 1 at these sizes for any
    # double-precision solver (dense or shift-invert); higher modes agree to ~1e-8
    np.testing.assert_allclose(s.natural_frequencies(6), dense, rtol=2e-6)
    if s.name.startswith("fem"):  # 200 elements: discretization error < 1e-8 on these modes
        np.testing.assert_allclose(s.natural_frequencies(6), exact_frequencies(PAPER, 6), rtol=2e-6)


def test_natural_frequencies_bad_input():
    s = fem_model(PAPER, 4)
    for bad in (0, -1, 2.5, "3", None):
        with pytest.raises(ValueError, match="n must be an integer >= 1"):
            s.natural_frequencies(bad)
    for bad in ("pinned", None, "Clamped"):
        with pytest.raises(ValueError, match="hub must be 'free' or 'clamped'"):
            s.natural_frequencies(2, hub=bad)
    with pytest.raises(ValueError, match="exceeds"):
        s.natural_frequencies(s.n_dof)
    assert s.natural_frequencies(s.n_dof - 1).size == s.n_dof - 1
    assert s.natural_frequencies(s.n_dof - 1, hub="clamped").size == s.n_dof - 1
    with pytest.raises(ValueError, match="no clamped-hub variant"):
        s.first_order().natural_frequencies(2, hub="clamped")


def test_first_order_frequencies_and_field():
    s = fem_model(PAPER, 5)
    fo = s.first_order()
    assert fo is s.first_order()  # cached
    np.testing.assert_allclose(fo.natural_frequencies(4), s.natural_frequencies(4), rtol=1e-9)
    q = np.random.default_rng(4).standard_normal(s.n_dof)
    x = np.linspace(0, PAPER.L, 9)
    np.testing.assert_allclose(fo.field(np.concatenate([q, 0 * q]), x), s.field(q, x), rtol=1e-14)
    np.testing.assert_allclose(s.field(q, x)[0], 0.0, atol=1e-15)  # clamped in the rotating frame
