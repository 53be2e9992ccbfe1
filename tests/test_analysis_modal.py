"""Analyses on any model: frequency tables, poles/zeros, frequency responses, figures, the eig CLI, the study."""

import argparse
import importlib.util
import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np
import pytest
from matplotlib.figure import Figure

from flexmodal import PAPER, exact_frequencies, fem_model
from flexmodal.analysis import (
    bode_compare,
    convergence_plot,
    convergence_study,
    eigen_plot,
    exact_tip_zeros,
    frequency_response,
    frequency_table,
    poles_zeros,
)
from flexmodal.cli import eig as eig_cli
from flexmodal.reductions.assumed import assumed_modes
from flexmodal.reductions.balancing import balanced
from flexmodal.reductions.modal import galerkin

P = PAPER
ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def models():
    fem = fem_model(P, 10)
    return {"fem:10": fem, "amm:3": assumed_modes(P, 3), "galerkin:4": galerkin(P, 4), "balanced:6": balanced(fem, 6)}


# --- frequency table ----------------------------------------------------------------------------
def test_frequency_table(models):
    t = frequency_table(models, 5)
    np.testing.assert_allclose(t.exact, exact_frequencies(P, 5))
    assert np.all(np.isnan(t.omega["amm:3"][3:])) and np.all(np.isfinite(t.omega["amm:3"][:3]))
    np.testing.assert_allclose(t.rel_error["galerkin:4"][:4], 0.0, atol=1e-12)
    text = str(t)
    assert "fem:10" in text and "balanced:6" in text and len(text.splitlines()) == 6
    d = json.loads(t.to_json())
    assert d["models"]["amm:3"]["omega"][3] is None and d["unit"] == "rad/s"
    assert t.to_markdown().count("\n") == 6


def test_frequency_table_from_specs_and_errors():
    t = frequency_table(["amm:2", "galerkin:2"], 2, p=P)
    assert list(t.omega) == ["amm:2/clamped-free", "galerkin:2"]
    with pytest.raises(ValueError, match="one Manipulator"):
        frequency_table({"a": assumed_modes(P, 2), "b": assumed_modes(P.with_(m=0.2), 2)}, 2)
    with pytest.raises(ValueError, match="several models are named"):
        frequency_table([assumed_modes(P, 2), assumed_modes(P, 2)], 2)
    with pytest.raises(ValueError, match="n must be"):
        frequency_table([assumed_modes(P, 2)], 0)


# --- poles and zeros ----------------------------------------------------------------------------
def _interlaced(poles, zeros):
    """0 < z1 < p1 < z2 < p2 < ... on the positive imaginary axis."""
    wp = np.sort(poles.imag[poles.imag > 1e-6])
    wz = np.sort(zeros.imag[zeros.imag > 1e-6])
    seq = np.empty(wp.size + wz.size)
    seq[0::2], seq[1::2] = wz, wp
    return wz.size == wp.size and np.all(np.diff(seq) > 0)


@pytest.mark.parametrize("name", ["fem:10", "galerkin:4", "amm:3"])
def test_collocated_zeros_on_imaginary_axis_interlace(models, name):
    poles, zeros = poles_zeros(models[name], "tau", "theta")
    assert np.sum(np.abs(poles) < 1e-9) == 2  # the rigid double pole
    assert np.all(np.abs(zeros.real) <= 1e-7 * np.maximum(np.abs(zeros), 1.0))
    assert _interlaced(poles, zeros)


def test_collocated_zeros_are_clamped_hub_frequencies():
    """Tau -> theta zeros = frequencies with the hub held: exact clamped-hub roots ((F1), docs/model.md §4.1)."""
    _, zeros = poles_zeros(galerkin(P, 5), "tau", "theta")
    wz = np.sort(zeros.imag[zeros.imag > 0])
    np.testing.assert_allclose(wz[:4], exact_frequencies(P, 4, hub="clamped"), rtol=1e-6)
    np.testing.assert_allclose(wz[:2], [6.7106, 62.4734], rtol=1e-4)


@pytest.mark.parametrize("name", ["fem:10", "galerkin:4"])
def test_noncollocated_tip_has_rhp_zeros(models, name):
    _, zeros = poles_zeros(models[name], "tau", "lL")
    rhp = zeros[zeros.real > 1e-6]
    assert rhp.size >= 1
    first = rhp[np.argmin(np.abs(rhp))]
    assert abs(first.imag) < 1e-6 and first.real == pytest.approx(exact_tip_zeros(P, 1)[0], rel=1e-3)


def test_exact_tip_zeros():
    """Zeros of tau -> l(L) of the PDE: real pairs, independent of Im and m; fem:40 converges to them."""
    z = exact_tip_zeros(P, 3)
    np.testing.assert_allclose(z, [42.28154, 228.48593, 564.21693], rtol=1e-6)
    np.testing.assert_allclose(exact_tip_zeros(P.with_(Im=1.0, m=2.0), 3), z, rtol=1e-12)
    _, zf = poles_zeros(fem_model(P, 20), "tau", "lL")
    zf = np.sort(zf[(zf.real > 0) & (np.abs(zf.imag) < 1e-6)].real)[:3]
    np.testing.assert_allclose(zf, z, rtol=2e-4)  # fem:20: 5e-7, 1.6e-5, 9.8e-5


def test_pencil_and_control_zeros_agree_on_small_model():
    g = galerkin(P, 3)
    _, z1 = poles_zeros(g, "tau", "lL")
    _, z2 = poles_zeros(g, "tau", "lL", method="control")
    assert z1.size == z2.size == 6
    assert max(np.abs(z2 - z).min() / abs(z) for z in z1) < 1e-8
    with pytest.raises(ValueError, match="unknown input"):
        poles_zeros(g, "torque", "theta")
    with pytest.raises(ValueError, match="zeros method"):
        poles_zeros(g, "tau", "theta", method="tf")


# --- frequency response and figures -----------------------------------------------------------------
def test_frequency_response_matches_second_order_solve():
    m = fem_model(P, 6)
    M, K = m.M.toarray(), m.K.toarray()
    w = np.array([0.7, 33.0, 555.0])
    H = frequency_response(m, w, inputs=["tau", "F"], outputs=["theta", "lL", "lxxx_L"])
    for k, wk in enumerate(w):
        X = np.linalg.solve(-(wk**2) * M + K, m.B[:, :2])
        th, lL = m.outputs["theta"].cq @ X, m.outputs["lL"].cq @ X
        o = m.outputs["lxxx_L"]
        sh = -(wk**2) * (o.ca @ X) + o.du[:2]
        np.testing.assert_allclose(H[:, :, k], np.vstack([th, lL, sh]), rtol=1e-9, atol=1e-14)


def test_figures(models, tmp_path):
    fig = bode_compare(models, "tau", "lL", omega=np.logspace(0, 3, 200))
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    fig.savefig(tmp_path / "bode.png")
    fig = eigen_plot(models, n_error=4)
    assert isinstance(fig, Figure) and len(fig.axes) == 3
    fig.savefig(tmp_path / "eig.png")
    assert (tmp_path / "eig.png").stat().st_size > 10_000


def test_convergence_study(tmp_path):
    study = convergence_study(
        P,
        {"amm:{n}/clamped-free": [1, 2, 4], "galerkin pinned-free": [galerkin(P, n, "pinned-free") for n in (2, 4)]},
        n=2,
    )
    err = study.rel_error("amm:{n}/clamped-free")
    assert np.isnan(err[0, 1]) and np.all(np.diff(err[:, 0]) < 0)
    assert study.families["galerkin pinned-free"]["sizes"] == [2, 4]
    assert "amm:4/clamped-free" in study.to_markdown()
    json.dumps(study.to_dict())
    convergence_plot(study).savefig(tmp_path / "conv.png")


# --- CLI and study -----------------------------------------------------------------------------------
def test_eig_cli(tmp_path, capsys):
    ap = argparse.ArgumentParser()
    eig_cli.add_arguments(ap)
    args = ap.parse_args(
        ["--models", "amm:2,galerkin:3", "--out", str(tmp_path), "--n", "3", "--json", "--bode", "F:lxxx_L"]
    )
    assert eig_cli.run(args) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["frequencies"]["models"]) == {"amm:2/clamped-free", "galerkin:3"}
    assert ap.parse_args([]).models == "fd:100,fem:40,amm:4,galerkin:6"
    for f in (
        "eigenvalues.png",
        "convergence.png",
        "bode_F_lxxx_L.png",
        "frequencies.json",
        "frequencies.md",
        "convergence.json",
    ):
        assert (tmp_path / f).exists(), f
    with pytest.raises(ValueError, match="--bode"):
        eig_cli.run(ap.parse_args(["--models", "amm:2", "--out", str(tmp_path), "--bode", "tau-theta"]))


def test_eigen_plots_study_quick(tmp_path):
    spec = importlib.util.spec_from_file_location("eigen_plots", ROOT / "studies" / "eigen_plots.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    res = mod.main(quick=True, out=str(tmp_path))
    # clamped-free cantilever basis, 4 modes: first frequency 11.8015 rad/s (docs/reductions.md §1: 11.802 to 5 digits)
    assert res["amm:4/clamped-free"]["omega"][0] == pytest.approx(11.8015, abs=1e-4)
    assert res["balanced"]["error"] <= res["balanced"]["bound"]
    assert (tmp_path / "eigenvalues.png").exists()
