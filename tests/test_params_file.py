"""Manipulator.from_file / to_file (TOML) and ``--params FILE`` on every command."""

import json

import pytest

import flexmodal.io as fio
from flexmodal.cli import COMMANDS, build_parser, main
from flexmodal.cli.common import params_from
from flexmodal.params import PAPER, Manipulator

ARM = Manipulator(EI=2.5, rho=0.3, L=1.2, Im=0.05, m=1e-9)


def test_round_trip_is_exact(tmp_path):
    path = ARM.to_file(tmp_path / "arm.toml")
    assert Manipulator.from_file(path) == ARM
    text = (tmp_path / "arm.toml").read_text()
    assert "EI = 2.5" in text and "m = 1e-09" in text


def test_hand_written_file_with_integers(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text("EI = 3\nrho = 0.21\nL = 1\nIm = 0.1\nm = 0.15\n")
    assert Manipulator.from_file(f) == PAPER


@pytest.mark.parametrize(
    "text, match",
    [
        (
            "EI = 3\nrho = 0.21\nL = 1\nIm = 0.1\nm = 0.15\nmass = 2\nzeta = 0.1\n",
            r"unknown parameter\(s\) \['mass', 'zeta'\]",
        ),
        ("EI = 3\nrho = 0.21\nL = 1\n", r"missing parameter\(s\) \['Im', 'm'\]"),
        ("EI = 3\nrho = 0.21\nL = 1\nIm = 0.1\nm = -0.15\n", "m must be >= 0"),
        ("EI = '3'\nrho = 0.21\nL = 1\nIm = 0.1\nm = 0.15\n", "EI must be a number"),
        ("EI = true\nrho = 0.21\nL = 1\nIm = 0.1\nm = 0.15\n", "EI must be a number"),
        ("EI = = 3\n", "not a TOML file"),
        ("[arm]\nEI = 3\n", r"unknown parameter\(s\) \['arm'\]"),
    ],
)
def test_bad_files_are_named(tmp_path, text, match):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ValueError, match=match):
        Manipulator.from_file(f)


def test_failed_write_leaves_the_old_file(tmp_path, monkeypatch):
    path = PAPER.to_file(tmp_path / "p.toml")
    before = open(path).read()

    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(fio.os, "replace", boom)
    with pytest.raises(OSError):
        ARM.to_file(path)
    assert open(path).read() == before
    assert list(tmp_path.iterdir()) == [tmp_path / "p.toml"]


@pytest.mark.parametrize("name", [c[0] for c in COMMANDS])
def test_every_command_takes_params_and_flags_override(tmp_path, name):
    path = ARM.to_file(tmp_path / "arm.toml")
    args = build_parser().parse_args([name, "--params", path])
    assert params_from(args) == ARM
    args = build_parser().parse_args([name, "--params", path, "--m", "0.4"])
    assert params_from(args) == ARM.with_(m=0.4)
    assert params_from(build_parser().parse_args([name, "--L", "2"])) == PAPER.with_(L=2.0)


def test_modes_command_uses_the_file(tmp_path, capsys):
    path = ARM.to_file(tmp_path / "arm.toml")
    assert main(["modes", "--params", path, "--model", "fem:8", "--n", "2", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["parameters"] == ARM.to_dict()


def test_missing_or_bad_file_is_a_clean_cli_error(tmp_path, capsys):
    assert main(["modes", "--params", str(tmp_path / "nope.toml")]) == 2
    assert "--params" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("EI = 3\nrho = 0.21\nL = 1\nIm = 0.1\nm = 0.15\nfoo = 1\n")
    assert main(["eig", "--params", str(bad)]) == 2
    assert "unknown parameter(s) ['foo']" in capsys.readouterr().err
