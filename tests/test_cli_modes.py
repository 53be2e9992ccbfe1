"""``flexmodal modes``: JSON output, table output, error exit codes."""

import json

import numpy as np
import pytest

from flexmodal.cli import main
from flexmodal.params import PAPER
from flexmodal.pde.exact import exact_frequencies


def test_modes_json(capsys):
    assert main(["modes", "--n", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["n"] == 3 and out["hub"] == "free"
    assert out["parameters"] == PAPER.to_dict()
    np.testing.assert_allclose(out["exact"], exact_frequencies(PAPER, 3), rtol=1e-15)
    # typed in from docs/model.md §4.3: 11.7991, 63.4183, 193.9450 rad/s
    np.testing.assert_allclose(out["exact"], [11.7991, 63.4183, 193.9450], atol=5e-5)
    assert set(out["models"]) == {"fd:100", "fem:20"}
    for name, d in out["models"].items():
        w = np.array(d["omega"])
        np.testing.assert_allclose(d["rel_error"], (w - out["exact"]) / np.array(out["exact"]), rtol=1e-12)
        assert np.max(np.abs(d["rel_error"])) < (1e-3 if name.startswith("fd") else 2e-5)


def test_modes_json_clamped_and_parameters(capsys):
    assert main(["modes", "--n", "2", "--hub", "clamped", "--m", "0", "--model", "exact,fem:10", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["hub"] == "clamped" and out["parameters"]["m"] == 0.0
    lam = np.sqrt(np.array(out["exact"]) / PAPER.omega0)
    np.testing.assert_allclose(lam, [1.87510407, 4.69409113], atol=5e-9)
    assert list(out["models"]) == ["fem:10"]


def test_modes_table(capsys):
    assert main(["modes", "--n", "4"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("natural frequencies, hub free")
    assert "fd:100" in out[1] and "fem:20" in out[1]
    assert len(out) == 2 + 4
    assert float(out[2].split()[1]) == pytest.approx(11.79912857, abs=1e-8)


@pytest.mark.parametrize(
    "argv, message",
    [
        (["modes", "--model", "fd:x"], "not an integer"),
        (["modes", "--model", "bogus:3"], "unknown model kind"),
        (["modes", "--model", "fd100"], "model spec must look like"),
        (["modes", "--model", "fd:2"], "n_segments must be an integer >= 4"),
        (["modes", "--model", "fem:0"], "n_elements must be an integer >= 1"),
        (["modes", "--model", "fem:4/shape"], "unknown option '/shape' for fem; allowed: /flux, /element, /visc"),
        (["modes", "--n", "0"], "n must be an integer >= 1"),
        (["modes", "--EI", "-3"], "EI must be > 0"),
        (["modes", "--rho", "nan"], "rho must be finite"),
    ],
)
def test_modes_bad_input_returns_2(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("flexmodal modes: error:") and message in err


def test_modes_argparse_errors_exit_2(capsys):
    for argv in (["modes", "--hub", "pinned"], ["modes", "--n", "three"], ["nosuchcommand"]):
        with pytest.raises(SystemExit) as exc:
            main(argv)
        assert exc.value.code == 2
    capsys.readouterr()
