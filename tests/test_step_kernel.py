"""The compiled ETDRK4 step (flexmodal.engine.kernel, docs/simulation.md §3): the same step as
the numpy one to round-off on every law, reference and disturbance kind; the symbolic time inputs
equal the numeric ones; the numpy path runs where no symbolic form exists.
"""

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import flexmodal as fm
import flexmodal.engine.integrate
import flexmodal.engine.symbolic
from flexmodal import ClosedLoop, SimulationDiverged, simulate
from flexmodal.controllers import RBFNN, AdaptiveBoundary, BoundaryPD, BoundaryPDRBF, JointPD
from flexmodal.disturbances import FromCallable, as_disturbance
from flexmodal.engine.etdrk4 import AdaptiveETD
from flexmodal.engine.kernel import compiled_rhs, step_kernel
from flexmodal.engine.run import modal_split

P = fm.PAPER
REFS = {"step": 0.5, "quintic": fm.reference.quintic(0.5, 1.0), "filtered": fm.reference.filtered(0.5, 0.2, 3)}
CASES = [
    ("fd:10/node", BoundaryPDRBF(), "quintic", "sinusoidal"),
    ("fd:20/node", RBFNN(), "step", "constant"),
    ("fem:6", BoundaryPD(), "filtered", "sinusoidal"),
    ("galerkin:4", JointPD(), "quintic", "constant"),
    ("amm:3", BoundaryPDRBF(), "filtered", "constant"),
    ("fd:10/node", AdaptiveBoundary(), "step", "sinusoidal"),
]


def _pair(spec, law, ref, dist, t_final=1.5):
    cl = ClosedLoop(fm.build_model(spec, P), law, REFS[ref])
    d = as_disturbance(dist)
    split, mf = modal_split(cl)
    kern = step_kernel(split, d)
    assert kern is not None
    runs = [
        AdaptiveETD(split, cl.shifted(d), modal=mf, kernel=k).run(cl.initial_state(), [0.0, t_final])
        for k in (None, kern)
    ]
    return runs


@pytest.mark.parametrize("spec,law,ref,dist", CASES, ids=[f"{c[0]}-{type(c[1]).__name__}-{c[2]}" for c in CASES])
def test_kernel_step_equals_the_numpy_step(spec, law, ref, dist):
    a, b = _pair(spec, law, ref, dist)
    assert a.n_steps == b.n_steps and a.n_rejected == b.n_rejected
    np.testing.assert_allclose(b.t0, a.t0, rtol=0, atol=1e-13)
    t = np.linspace(0.0, 1.5, 601)
    ya, yb = a.dense(a.signal_rows, t), b.dense(b.signal_rows, t)
    scale = np.maximum(np.abs(ya).max(axis=0), 1e-12)
    assert (np.abs(ya - yb).max(axis=0) / scale).max() < 1e-9


def test_projection_in_the_kernel():
    """AdaptiveBoundary's m_hat is held at its lower bound by both paths alike (etdrk4 forced)."""
    model = fm.fd_model(P, 10, tip_shear="node")
    r = simulate(model, AdaptiveBoundary(), 0.3, dt=1e-3, disturbance="sinusoidal", method="etdrk4")
    assert r.meta["step_kernel"] == "casadi" and r["m_hat"].min() >= 0.01 - 1e-15


@settings(max_examples=30, deadline=None)
@given(st.floats(-0.5, 3.0), st.sampled_from(sorted(REFS)), st.sampled_from(["constant", "sinusoidal"]))
def test_symbolic_time_inputs_equal_the_numeric_ones(t, ref, dist):
    ts = ca.SX.sym("t")
    r = fm.reference.as_reference(REFS[ref])
    f = ca.Function("r", [ts], [ca.vertcat(*r.symbolic(ts))])
    np.testing.assert_allclose(np.array(f(t)).ravel(), np.array(r(t), dtype=float), rtol=1e-13, atol=1e-15)
    d = as_disturbance(dist)
    g = ca.Function("d", [ts], [d.symbolic(ts)])
    np.testing.assert_allclose(np.array(g(t)).ravel(), d(t), rtol=1e-13, atol=1e-15)


class _Ref:
    """A user reference without a symbolic form."""

    final = 0.5

    def __call__(self, t):
        return fm.reference.quintic(0.5, 1.0)(t)


def test_numpy_path_where_there_is_no_symbolic_form():
    model = fm.fd_model(P, 10, tip_shear="node")
    kw = dict(dt=1e-3, theta_d=fm.reference.quintic(0.5, 1.0))
    ref = simulate(model, BoundaryPDRBF(), 0.5, disturbance="constant", **kw)
    assert ref.meta["step_kernel"] == "casadi"
    a = simulate(model, BoundaryPDRBF(), 0.5, disturbance=FromCallable(lambda t: (0.5, -0.5)), **kw)
    b = simulate(model, BoundaryPDRBF(), 0.5, disturbance="constant", dt=1e-3, theta_d=_Ref())
    for r in (a, b):
        assert r.meta["step_kernel"] == "numpy"
        assert np.abs(r["theta"] - ref["theta"]).max() < 1e-12


def test_divergence_through_the_kernel():
    """The unstable element-shear FE closed loop (tests/test_integrate_adaptive.py) diverges on
    the compiled step as on the numpy one.
    """
    cl = ClosedLoop(fm.fem_model(P, 8, tip_shear="element"), BoundaryPD(), 0.5)
    d = as_disturbance("constant")
    split, mf = modal_split(cl)
    kern = step_kernel(split, d)
    assert kern is not None
    for k in (None, kern):
        with pytest.raises(SimulationDiverged, match=r"diverged at t = "):
            AdaptiveETD(split, cl.shifted(d), modal=mf, kernel=k).run(cl.initial_state(), [0.0, 1.0])


@pytest.mark.parametrize(
    "law", [BoundaryPDRBF(), RBFNN(), AdaptiveBoundary(), BoundaryPD()], ids=lambda c: type(c).__name__
)
@pytest.mark.parametrize("ref", ["step", "quintic"])
def test_compiled_rhs_equals_the_numpy_rhs(law, ref):
    """The explicit leapfrog's compiled right-hand side (flexmodal.engine.kernel.compiled_rhs) is
    ClosedLoop.rhs to round-off at random states, disturbances and times.
    """
    cl = ClosedLoop(fm.fd_model(P, 10, tip_shear="node"), law, REFS[ref])
    n_d = 3 if cl.moving else 2
    f = compiled_rhs(cl, n_d)
    rng = np.random.default_rng(5)
    for _ in range(20):
        z = cl.initial_state() + 0.1 * rng.normal(size=cl.n_z)
        d = np.r_[rng.normal(size=2), rng.uniform(0.0, 1.5)][:n_d]
        ref_f = cl.rhs(z, d)
        np.testing.assert_allclose(f(z, d), ref_f, rtol=1e-12, atol=1e-12 * np.abs(ref_f).max())


def test_leapfrog_with_and_without_the_compiled_rhs(monkeypatch):
    model = fm.fd_model(P, 10, tip_shear="node")
    kw = dict(dt=5e-4, theta_d=fm.reference.quintic(0.5, 1.0), disturbance="sinusoidal", method="explicit")
    a = simulate(model, BoundaryPDRBF(), 0.5, **kw)
    monkeypatch.setattr(flexmodal.engine.integrate, "compiled_rhs", lambda cl, n: None)
    b = simulate(model, BoundaryPDRBF(), 0.5, **kw)
    for nm in ("theta", "yL", "F", "W1_2"):
        assert np.abs(a[nm] - b[nm]).max() <= 1e-10 * max(1.0, np.abs(b[nm]).max())  # round-off, F amplifies it


def test_without_casadi_buffers_the_numpy_paths_run(monkeypatch):
    """An old casadi without Function.buffer: no kernel, no compiled right-hand side, same runs."""
    model = fm.fd_model(P, 10, tip_shear="node")
    a = simulate(model, BoundaryPDRBF(), 0.3, dt=1e-3, disturbance="constant")
    monkeypatch.setattr(flexmodal.engine.symbolic, "HAS_BUFFER", False)
    b = simulate(model, BoundaryPDRBF(), 0.3, dt=1e-3, disturbance="constant")
    assert (a.meta["step_kernel"], b.meta["step_kernel"]) == ("casadi", "numpy")
    assert np.abs(a["theta"] - b["theta"]).max() < 1e-12
    assert compiled_rhs(ClosedLoop(model, BoundaryPDRBF(), 0.5), 2) is None


def test_accept_copies_the_step_out_and_steps_on_from_it():
    """The kernel keeps its state in its own buffers: accept() copies the new state and beta out
    and the next attempt starts from that state, as after load() of it.
    """
    _a, b = _pair("fd:6/node", BoundaryPDRBF(), "step", "constant", t_final=0.05)
    kern, n, h = b.kernel, b.n_used, 1e-3
    nu0, ymax, tab = np.zeros(len(b.Bm[0])) + 0.01, np.ones(b.monitor.shape[0]), b.table(h)
    kern.load(b.W[1])
    err, nu1, _ = kern.attempt(nu0, 0.0, h, tab, ymax)
    w_out, beta_out = np.empty(n, complex), np.empty((3, n), complex)
    kern.accept(w_out, beta_out)
    np.testing.assert_array_equal(w_out, kern.w1)
    second = kern.attempt(nu1, h, h, tab, ymax)[0], kern.w1.copy()
    kern.load(w_out)
    again = kern.attempt(nu1, h, h, tab, ymax)[0], kern.w1.copy()
    assert np.isfinite(err) and second[0] == again[0]
    np.testing.assert_array_equal(second[1], again[1])
