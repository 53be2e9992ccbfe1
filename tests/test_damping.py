"""Physical damping (docs/model.md (M1d)-(M4d), (D7), §5.5): parameters, damping matrices,
measurements, damping ratios against the PDE, simulation, balanced truncation, refusals.
"""

import itertools
import json

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

import flexmodal
from flexmodal import assumed_modes, balanced, exact_frequencies, fd_model, fem_model, galerkin
from flexmodal.cli import build_parser, main
from flexmodal.cli.common import params_from
from flexmodal.controllers import LAWS, OpenLoop, build_controller
from flexmodal.damping import damping_matrix, with_damping
from flexmodal.engine.result import load_result
from flexmodal.lti import frequency_response
from flexmodal.lyapunov import conditions, energy_balance, feasible_alpha
from flexmodal.outputs import mechanical_outputs
from flexmodal.params import DAMPING, PAPER, Manipulator
from flexmodal.pde.viscosity import modal_viscosity
from flexmodal.reductions.balancing import BalancedTruncation
from flexmodal.system import SecondOrderSystem

#: all three dampings at once (c [s], mu [N s/m^2], B [N m s/rad])
DAMPED = PAPER.with_(kelvin_voigt=1e-4, viscous=0.02, hub_damping=0.01)
UNITS = {"kelvin_voigt": r"\[s\]", "viscous": r"\[N s/m\^2\]", "hub_damping": r"\[N m s/rad\]"}


# --- parameters ---------------------------------------------------------------------------------
@pytest.mark.parametrize("name", DAMPING)
@pytest.mark.parametrize("bad", [-1e-9, np.nan, np.inf, "1e-3", True, None])
def test_damping_fields_are_validated_naming_field_and_unit(name, bad):
    with pytest.raises(ValueError, match=rf"^{name} {UNITS[name]} must be"):
        PAPER.with_(**{name: bad})


def test_damping_defaults_zero_and_everywhere_a_manipulator_goes(tmp_path):
    assert (PAPER.kelvin_voigt, PAPER.viscous, PAPER.hub_damping) == (0.0, 0.0, 0.0) and not PAPER.damped
    assert PAPER.with_(kelvin_voigt=0, viscous=0.0, hub_damping=0) == PAPER
    assert list(DAMPED.to_dict())[-3:] == list(DAMPING) and DAMPED.damped
    assert Manipulator(**DAMPED.to_dict()) == DAMPED and DAMPED.undamped() == PAPER and PAPER.undamped() is PAPER
    path = DAMPED.to_file(tmp_path / "d.toml")
    assert Manipulator.from_file(path) == DAMPED
    assert "viscous = 0.02  # [N s/m^2]" in open(path).read()
    old = tmp_path / "old.toml"  # a file without the damping keys is the undamped plant
    old.write_text("EI = 3\nrho = 0.21\nL = 1\nIm = 0.1\nm = 0.15\n")
    assert Manipulator.from_file(old) == PAPER
    old.write_text("EI = 3\nrho = 0.21\nL = 1\nIm = 0.1\nm = 0.15\nhub_friction = 1\n")
    with pytest.raises(ValueError, match=r"unknown parameter\(s\) \['hub_friction'\]"):
        Manipulator.from_file(old)
    old.write_text("EI = 3\nrho = 0.21\nL = 1\nIm = 0.1\nm = 0.15\nviscous = -1\n")
    with pytest.raises(ValueError, match=r"viscous \[N s/m\^2\] must be >= 0"):
        Manipulator.from_file(old)


def test_cli_damping_flags_override_the_file(tmp_path):
    path = DAMPED.to_file(tmp_path / "d.toml")
    args = build_parser().parse_args(["modes", "--params", path, "--hub-damping", "0.5"])
    assert params_from(args) == DAMPED.with_(hub_damping=0.5)
    args = build_parser().parse_args(["eig", "--kelvin-voigt", "1e-5", "--viscous", "0.1"])
    assert params_from(args) == PAPER.with_(kelvin_voigt=1e-5, viscous=0.1)
    assert main(["modes", "--viscous", "-1"]) == 2


def test_modes_command_prints_damping_ratios(capsys):
    assert main(["modes", "--n", "2", "--model", "exact,fem:20", "--kelvin-voigt", "1e-5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    w, zeta = np.array(out["models"]["fem:20"]["omega"]), np.array(out["models"]["fem:20"]["zeta"])
    np.testing.assert_allclose(zeta, 1e-5 * w / 2, rtol=1e-6)
    assert main(["modes", "--n", "2", "--model", "fem:20"]) == 0
    assert "zeta" not in capsys.readouterr().out  # undamped: the table is unchanged


# --- defaults: every number as before ----------------------------------------------------------
def test_undamped_models_are_unchanged():
    """With the defaults no damping term is built: D is the same sparse zero / viscosity matrix /
    dense zero, the measurement rows have no rate parts, and a run is bitwise that of a model
    assembled without the damping code.
    """
    D0 = sp.csr_matrix((3, 3))
    assert with_damping(D0, PAPER, np.eye(3), np.eye(3), np.ones(3)) is D0
    fd = fd_model(PAPER, 20, tip_shear="node")
    assert sp.issparse(fd.D) and fd.D.nnz == 0
    visc = fd_model(PAPER, 20, viscosity="auto")
    assert (visc.D != modal_viscosity(visc.M, visc.K, 30.0)).nnz == 0
    amm = assumed_modes(PAPER, 3)
    assert isinstance(amm.D, np.ndarray) and not amm.D.any()
    for model in (fd, fem_model(PAPER, 8, tip_shear="element"), amm):
        for name in ("lxxx_L", "lxx_0"):
            o = model.outputs[name]
            assert not o.cv.any() and o.ca is None
        assert model.outputs["lxxx_L_t"].ca is None
    # fd:20/node rebuilt by hand with the pre-damping rows and D
    n = fd.n_dof
    rows = {k: fd.outputs[k].cq for k in ("theta", "yL", "lxxx_L", "lxx_0")}
    plain = SecondOrderSystem(
        fd.M,
        sp.csr_matrix(fd.M.shape),
        fd.K,
        fd.B,
        mechanical_outputs(n, rows["theta"], rows["yL"], rows["lxxx_L"], rows["lxx_0"], PAPER.L),
        PAPER,
        fd.name,
        fd.description,
        fd.field_map,
        fd.tip_shear,
    )
    law = build_controller("BoundaryPDRBF")
    a, b = flexmodal.simulate(fd, law, 0.3), flexmodal.simulate(plain, law, 0.3)
    for k in a.signals:
        assert np.asarray(a[k]).tobytes() == np.asarray(b[k]).tobytes(), k


# --- the damping matrix (D7) and the two facts it rests on ------------------------------------
def _models(p):
    return [
        fd_model(p, 20),
        fd_model(p, 20, tip_shear="node"),
        fem_model(p, 8),
        assumed_modes(p, 4, "clamped-free"),
        assumed_modes(p, 3, "clamped-mass"),
        assumed_modes(p, 4, "polynomial"),
        galerkin(p, 4),
        galerkin(p, 4, basis="pinned-free"),
        galerkin(fem_model(p, 10), 4),  # projects the FE model's D
    ]


def _dense(a):
    return a.toarray() if sp.issparse(a) else np.asarray(a)


@pytest.mark.parametrize("model", _models(DAMPED), ids=lambda m: m.name)
def test_stiffness_is_the_beam_alone_and_mass_splits(model):
    """K q = 0 for the rigid rotation, and M - Im t t^T - m b b^T gives it rho L^3/3 (FD: its
    trapezoid rule): K is the bending energy alone and the remainder of M the beam's kinetic
    energy alone.
    """
    p = model.p
    t, b = model.outputs["theta"].cq, model.outputs["lL"].cq
    M, K = _dense(model.M), _dense(model.K)
    # the FD grid's kinetic energy is the trapezoid rule's: rho sum w_i x_i^2 = rho L^3/3 (1 + 1/(2N^2))
    inertia = p.rho * p.L**3 / 3 * (1 + 0.5 / (model.n_dof - 1) ** 2 if model.name.startswith("fd:") else 1)
    q = np.zeros(model.n_dof)
    q[0] = 1.0 / t[0]  # the rigid rotation: theta = 1 (dof 0 is theta, or the rigid mode x/sqrt(J))
    assert t @ q == pytest.approx(1.0, rel=1e-14)
    np.testing.assert_allclose(model.field(q, np.linspace(0, p.L, 7)), 0.0, atol=1e-12)  # y = 0
    assert np.abs(K @ q).max() <= 1e-12 * np.abs(K).max() * np.abs(q).max()
    beam = M - p.Im * np.outer(t, t) - p.m * np.outer(b, b)
    assert q @ beam @ q == pytest.approx(inertia, rel=1e-12)
    # and D is (D7) of exactly these pieces, symmetric positive semi-definite
    D = _dense(model.D)
    expect = p.kelvin_voigt * K + p.viscous / p.rho * beam + p.hub_damping * np.outer(t, t)
    np.testing.assert_allclose(D, expect, rtol=0, atol=1e-12 * np.abs(expect).max())
    np.testing.assert_allclose(D, D.T, rtol=0, atol=1e-14 * np.abs(D).max())
    assert np.linalg.eigvalsh(0.5 * (D + D.T)).min() >= -1e-10 * np.abs(D).max()


def test_fem_mass_and_stiffness_are_the_beam_integrals():
    """On any q: q^T (M - Im e0 e0^T - m b b^T) q = rho int l^2 and q^T K q = EI int y''^2 (Gauss,
    exact for the Hermite cubics).
    """
    model = fem_model(DAMPED, 6)
    p = DAMPED
    q = np.random.default_rng(3).normal(size=model.n_dof)
    nodes = model.field_nodes
    xg, wg = np.polynomial.legendre.leggauss(5)
    x = np.concatenate([a + (bb - a) * (xg + 1) / 2 for a, bb in itertools.pairwise(nodes)])
    w = np.concatenate([(bb - a) * wg / 2 for a, bb in itertools.pairwise(nodes)])
    l_x = x * q[0] + model.field(q, x)
    t, b = model.outputs["theta"].cq, model.outputs["lL"].cq
    beam = model.M.toarray() - p.Im * np.outer(t, t) - p.m * np.outer(b, b)
    assert q @ beam @ q == pytest.approx(p.rho * np.sum(w * l_x**2), rel=1e-12)
    assert q @ model.K @ q == pytest.approx(p.EI * np.sum(w * model.field(q, x, 2) ** 2), rel=1e-12)


def test_damping_matrix_is_sparse_for_sparse_models():
    m = fem_model(DAMPED, 10)
    D = damping_matrix(DAMPED, m.M, m.K, m.outputs["lL"].cq)
    assert sp.issparse(D) and sp.issparse(m.D) and abs(D - m.D).max() == 0.0
    visc = fd_model(DAMPED, 20, viscosity="auto")  # the numerical viscosity stays and adds on top
    extra = visc.D - damping_matrix(DAMPED, visc.M, visc.K, visc.outputs["lL"].cq)
    assert abs(extra - modal_viscosity(visc.M, visc.K, 30.0)).max() <= 1e-12 * abs(visc.D).max()


# --- measurements: force and moment over EI ----------------------------------------------------
@pytest.mark.parametrize("tip_shear", ["flux", "node"])
def test_fd_hub_moment_identity_with_kelvin_voigt(tip_shear):
    """sum_i x_i (K q + c K qdot)_i = EI lxx_0(q, qdot): the damped moment of the beam on the hub."""
    model = fd_model(DAMPED, 30, tip_shear=tip_shear)
    rng = np.random.default_rng(1)
    q, qd = rng.normal(size=model.n_dof), rng.normal(size=model.n_dof)
    x = np.arange(model.n_dof) * DAMPED.L / 30  # node i is dof i (dof 0 is theta, x_0 = 0)
    c = DAMPED.kelvin_voigt
    moment = x @ (model.K @ (q + c * qd))
    o = model.outputs["lxx_0"]
    assert DAMPED.EI * (o.cq @ q + o.cv @ qd) == pytest.approx(moment, rel=1e-10)
    assert np.array_equal(o.cv, c * o.cq)


@pytest.mark.parametrize("model", [fem_model(DAMPED, 8, tip_shear="element"), assumed_modes(DAMPED, 3)], ids=str)
def test_configuration_shear_gets_the_stress_rate(model):
    c = DAMPED.kelvin_voigt
    s, st, h = (model.outputs[k] for k in ("lxxx_L", "lxxx_L_t", "lxx_0"))
    assert np.array_equal(s.cv, c * s.cq) and np.array_equal(h.cv, c * h.cq)
    assert np.array_equal(st.cv, s.cq) and np.array_equal(st.ca, c * s.cq) and not st.cq.any()


def _balance_error(model, dt, node_cell=0.0):
    """Largest |m_eff l_tt(L) + mu dx/2 l_t(L) - EI lxxx_L - F - p2| / max |EI lxxx_L| along a damped run."""
    p = model.p
    r = flexmodal.simulate(model, build_controller("BoundaryPD"), 0.3, dt=dt)
    lt = np.asarray(r["lL_t"])
    acc = np.gradient(lt, r.t, edge_order=2)
    force = p.EI * np.asarray(r["lxxx_L"])
    lhs = (p.m + p.rho * node_cell) * acc + p.viscous * node_cell * lt
    return np.abs(lhs - force - np.asarray(r["F"]) - np.asarray(r["p2"]))[2:-2].max() / np.abs(force).max()


@pytest.mark.parametrize(
    "model, cell",
    [(fem_model(DAMPED, 20), 0.0), (fd_model(DAMPED, 40), 0.0), (fd_model(DAMPED, 40, tip_shear="node"), 1 / 80)],
    ids=["fem:20", "fd:40", "fd:40/node"],
)
def test_tip_force_balance_along_a_damped_run(model, cell):
    """The balance m l_tt(L) = EI lxxx_L + F + p2 (the node shear: the tip node's half cell too), to the
    accuracy of differentiating l_t(L): the residual falls as dt^2 (measured 4.5e-4 -> 1.1e-4 on
    fem:20, 4.1e-4 -> 1.0e-4 on fd:40, 5.0e-4 -> 1.3e-4 on fd:40/node).
    """
    e1, e2 = _balance_error(model, 5e-5, cell), _balance_error(model, 2.5e-5, cell)
    assert e1 < 1e-3 and e2 < e1 / 3


# --- damping ratios against the PDE -------------------------------------------------------------
def test_kelvin_voigt_ratios_are_c_omega_over_two():
    """Kelvin-Voigt alone: zeta_k = c omega_k / 2 with omega_k the PDE's undamped frequency (measured on
    fem:40: 7.6e-9, 6.6e-8, 6.8e-7 relative, the FE frequency errors).
    """
    c = 1e-5
    zeta = fem_model(PAPER.with_(kelvin_voigt=c), 40).damping_ratios(3)
    np.testing.assert_allclose(zeta, c * exact_frequencies(PAPER, 3) / 2, rtol=2e-6)


def test_viscous_ratios_are_mass_proportional_on_the_clamped_beam():
    """Viscous damping alone, hub clamped, m = 0: zeta_k = mu / (2 rho omega_k) for every mode (to the model's
    own frequencies 1.5e-10; to the PDE's 6.3e-9 ... 1.1e-5, the FE frequency errors).
    """
    p = PAPER.with_(m=0.0, viscous=0.05)
    model = fem_model(p, 40)
    zeta = model.damping_ratios(5, hub="clamped")
    np.testing.assert_allclose(zeta, 0.05 / (2 * p.rho * model.natural_frequencies(5, hub="clamped")), rtol=1e-8)
    np.testing.assert_allclose(zeta, 0.05 / (2 * p.rho * exact_frequencies(p.undamped(), 5, hub="clamped")), rtol=2e-5)


def test_hub_damping_moves_the_rigid_pole_to_minus_b_over_j():
    """B alone: the double root at 0 becomes 0 and -B/J (relative 1.2e-7 at B = 1e-3, fem:20)."""
    B = 1e-3
    lam = fem_model(PAPER.with_(hub_damping=B), 20).poles()
    lam = lam[np.argsort(np.abs(lam))]
    assert abs(lam[0]) < 1e-9 and abs(lam[1].imag) == 0.0
    assert lam[1].real == pytest.approx(-B / PAPER.J, rel=1e-6)
    assert fem_model(PAPER, 20).damping_ratios(2) == pytest.approx(0.0, abs=1e-10)


def test_damping_ratios_api():
    model = fem_model(PAPER.with_(kelvin_voigt=0.05), 8)  # c omega_k / 2 > 1 from omega = 40 rad/s on
    zeta = model.damping_ratios(1)
    assert zeta[0] == pytest.approx(0.05 * model.natural_frequencies(1)[0] / 2, rel=1e-10)
    with pytest.raises(ValueError, match="overdamped"):
        model.damping_ratios(3)
    with pytest.raises(ValueError, match="n must be an integer"):
        model.damping_ratios(0)
    fo = fem_model(DAMPED, 8).first_order()
    np.testing.assert_allclose(fo.damping_ratios(3), fem_model(DAMPED, 8).damping_ratios(3), rtol=1e-6)
    with pytest.raises(ValueError, match="clamped-hub"):
        fo.damping_ratios(1, hub="clamped")


# --- simulation -------------------------------------------------------------------------------
@pytest.mark.parametrize("p", [PAPER.with_(kelvin_voigt=1e-3), DAMPED], ids=["c", "c+mu+B"])
def test_first_mode_energy_decays_at_two_zeta_omega(p):
    """Open loop from the first elastic mode: the energy decays at 2 zeta_1 omega_1 (measured
    rel. 1.1e-5 and 6.5e-6 over 10 s).
    """
    model = fem_model(p, 20)
    _, V = sla.eigh(model.K.toarray(), model.M.toarray())
    r = flexmodal.simulate(model, OpenLoop(), 10.0, dt=1e-2, x0=np.r_[V[:, 1], np.zeros(model.n_dof)])
    rate = -np.polyfit(r.t, np.log(np.asarray(r["energy"])), 1)[0]
    expect = 2 * model.damping_ratios(1)[0] * model.natural_frequencies(1)[0]
    assert rate == pytest.approx(expect, rel=1e-4)


@pytest.mark.parametrize("law", [law for law in LAWS if law != "AdaptiveBoundary"])
def test_damped_models_simulate_with_every_law(law):
    for spec in ("fd:20", "fem:8", "galerkin:4"):
        r = flexmodal.simulate(flexmodal.build_model(spec, DAMPED), build_controller(law), 0.3)
        assert r.meta["method"] == "etdrk4" and np.isfinite(np.asarray(r["theta"])).all()
        assert r.meta["parameters"] == DAMPED.to_dict()


def test_adaptive_law_on_the_default_damped_models():
    """AdaptiveBoundary (its default method, TR-BDF2) on the force-balance shear, folded."""
    r = flexmodal.simulate(fd_model(DAMPED, 20), build_controller("AdaptiveBoundary"), 0.3)
    assert np.isfinite(np.asarray(r["theta"])).all()


def test_old_result_files_load_with_their_model(tmp_path):
    """Files written before the damping fields (five parameters) are the undamped plant's."""
    model = fd_model(PAPER, 10)
    path = flexmodal.simulate(model, build_controller("BoundaryPD"), 0.05).save(tmp_path / "r.npz")
    with np.load(path) as z:
        arrays = dict(z)
    meta = json.loads(str(arrays["meta"]))
    meta["parameters"] = {k: meta["parameters"][k] for k in ("EI", "rho", "L", "Im", "m")}
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)
    assert load_result(path, model).meta["parameters"] == meta["parameters"]
    with pytest.raises(ValueError, match="other parameters"):
        load_result(path, fd_model(DAMPED, 10))


# --- balanced truncation ----------------------------------------------------------------------
def _response(sys, omega):
    fo = sys.first_order()
    iy = [fo.index(n) for n in ("theta", "lL")]
    return frequency_response((fo.A, fo.B, fo.C[iy], fo.D[iy]), omega)


@pytest.mark.parametrize(
    "p, n_rigid", [(PAPER.with_(kelvin_voigt=1e-4), 2), (DAMPED, 1)], ids=["kelvin-voigt", "all three"]
)
def test_balanced_truncation_of_a_damped_model(p, n_rigid):
    """With zeta = 0 the source's own damping is all there is: the reduction matches the full model (with
    the single integrator of (R8b) when the damping acts on the rigid mode).
    """
    full = fem_model(p, 16)
    bt = BalancedTruncation(full, zeta=0.0)
    red = bt.reduce(10)
    assert red.n_states == 10 + n_rigid and red.state_names[:n_rigid] == ("rigid", "rigid_t")[:n_rigid]
    omega = np.logspace(-2, 3, 60)
    G = _response(full, omega)
    assert np.abs(G - _response(red, omega)).max() < 1e-4 * np.abs(G).max()
    assert bt.sampled_error(10) <= bt.error_bound(10)
    assert "physical damping" in red.description
    assert balanced(full, 10).n_states == 10 + n_rigid  # zeta = 0.005 added on top


def test_balanced_zeta_zero_needs_damped_elastic_modes():
    with pytest.raises(ValueError, match="needs zeta > 0"):
        BalancedTruncation(fem_model(PAPER, 8), zeta=0.0)
    with pytest.raises(ValueError, match="every elastic mode"):  # the hub damper leaves a mode undamped
        BalancedTruncation(fem_model(PAPER.with_(hub_damping=0.01), 20), zeta=0.0)


# --- refusals ---------------------------------------------------------------------------------
def test_lyapunov_conditions_refuse_damped_plants():
    with pytest.raises(ValueError, match=r"p is damped \(viscous = 0.02\).*undamped beam, docs/lyapunov.md"):
        conditions(PAPER.with_(viscous=0.02), 60, 30, 20, 0.5)
    with pytest.raises(ValueError, match="undamped beam"):
        feasible_alpha(DAMPED, 60, 30, 20)
    r = flexmodal.simulate(fd_model(DAMPED, 10), build_controller("BoundaryPD"), 0.05)
    with pytest.raises(ValueError, match="the run's plant is damped"):
        energy_balance(r)


def test_adaptive_law_on_a_kelvin_voigt_configuration_shear_is_refused_clearly():
    """The rate of the Kelvin-Voigt force, r(qdot + c qddot), feeds the input through; the engine
    refuses a nonlinear law that reads it (docs/model.md §5.5).
    """
    with pytest.raises(ValueError, match="input feedthrough"):
        flexmodal.simulate(fd_model(DAMPED, 20, tip_shear="node"), build_controller("AdaptiveBoundary"), 0.1)


@pytest.mark.parametrize(
    "call",
    [
        lambda p: flexmodal.exact_frequencies(p, 3),
        lambda p: flexmodal.exact_modes(p, 3),
        lambda p: flexmodal.pde_model(p).high_frequency_damping(flexmodal.controllers.BoundaryPD()),
    ],
    ids=["exact_frequencies", "exact_modes", "pde high_frequency_damping"],
)
@pytest.mark.parametrize("field", ["kelvin_voigt", "viscous", "hub_damping"])
def test_the_undamped_truths_refuse_a_damped_plant(call, field):
    """The exact modes (F1)/(F2) and the undamped branch of docs/model.md §6.4 are the undamped beam's:
    no silent undamped answer (the PDE model itself carries the damping, tests/test_pde_damped.py).
    """
    with pytest.raises(
        ValueError, match=rf"derived for the undamped beam, and this plant is damped \(.*{field} = 0.01"
    ):
        call(flexmodal.PAPER.with_(**{field: 0.01}))
    call(flexmodal.PAPER)  # the undamped plant is answered
