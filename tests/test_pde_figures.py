"""The PDE as the reference of the eig figures and as a spec wherever one is accepted."""

import numpy as np

import flexmodal as fm
from flexmodal.analysis.modal import bode_compare, eigen_plot
from flexmodal.cli import main

P = fm.PAPER


def test_bode_and_eigen_figures_carry_the_pde_reference():
    fig = bode_compare([fm.fem_model(P, 8)], "tau", "lL")
    ax = fig.axes[0]
    ref = [ln for ln in ax.get_lines() if ln.get_label().startswith("pde")]
    assert len(ref) == 1
    fem = next(ln for ln in ax.get_lines() if ln.get_label() == "fem:8")
    w = ref[0].get_xdata()
    lo = w < 30.0  # below the second mode fem:8 and the PDE agree to plotting accuracy
    np.testing.assert_allclose(fem.get_ydata()[lo], ref[0].get_ydata()[lo], rtol=1e-3)
    fig = eigen_plot([fm.fem_model(P, 8)], n_error=4, max_freq=500.0)
    labels = fig.axes[0].get_legend_handles_labels()[1]
    assert any(lb.startswith("pde (exact, reference; 4)") for lb in labels)  # 11.8, 63.4, 193.9, 399.1
    np.testing.assert_allclose(
        fm.pde_model(P).poles(4)[2:].imag, [fm.exact_frequencies(P, 1)[0], -fm.exact_frequencies(P, 1)[0]]
    )


def test_pde_spec_on_the_command_line(tmp_path, capsys):
    assert main(["eig", "--models", "pde,fem:8", "--out", str(tmp_path), "--n", "3", "--no-convergence"]) == 0
    assert (tmp_path / "bode_tau_theta.png").stat().st_size > 0
    assert "pde" in capsys.readouterr().out
