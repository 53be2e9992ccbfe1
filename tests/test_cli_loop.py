"""``flexmodal loop``: the table, strict JSON, ``--out`` files and the refusal of bad input."""

import contextlib
import io
import json
import math
import re
import time

import pytest

import flexmodal as fm
import flexmodal.cli.loop as loop_cli
from flexmodal.cli import COMMANDS, build_parser, main
from flexmodal.controllers.boundary import BoundaryPD
from flexmodal.params import PAPER
from flexmodal.pde.exact import exact_frequencies

# the cheap case: one law, one Kelvin-Voigt constant, two small grids
ARGV = ["loop", "--law", "BoundaryPD/no-m", "--kelvin-voigt", "1e-3", "--sizes", "4,8"]


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        status = main(argv)
    return status, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The text run and the --json run, each with --out; the table is computed once (the second
    run gets the first one's rows, for the same arguments).
    """
    real, seen = loop_cli.implementation_table, []

    def once(p, laws=None, **kw):
        key = (p, tuple(laws), repr(sorted(kw.items())))
        if not seen:
            seen.append((key, real(p, laws=laws, **kw)))
        assert seen[0][0] == key
        return seen[0][1]

    d_md, d_json = tmp_path_factory.mktemp("loop_md"), tmp_path_factory.mktemp("loop_json")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(loop_cli, "implementation_table", once)
        text = _run(ARGV + ["--out", str(d_md)])
        js = _run(ARGV + ["--json", "--out", str(d_json)])
    return (*text, d_md), (*js, d_json)


@pytest.fixture(scope="module")
def text_run(runs):
    return runs[0]


@pytest.fixture(scope="module")
def json_run(runs):
    return runs[1]


@pytest.fixture(scope="module")
def reference_margin():
    p = PAPER.with_(kelvin_voigt=1e-3)
    return fm.pde_model(p).delay_margin(BoundaryPD(tip_rate_term=False))


def _strict_loads(text):
    def refuse(token):
        raise ValueError(f"non-standard JSON token {token}")

    return json.loads(text, parse_constant=refuse)


def test_loop_is_a_command():
    assert "loop" in [c[0] for c in COMMANDS]
    assert "loop" in build_parser().format_help()
    args = build_parser().parse_args(["loop"])  # the defaults
    assert args.law is None and args.sizes == "10,20" and args.out is None and not args.json


def test_main_help_lists_loop(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    assert re.search(r"^\s+loop\s", capsys.readouterr().out, re.M)


def test_loop_help_documents_the_kelvin_voigt_rule(capsys):
    with pytest.raises(SystemExit):
        main(["loop", "--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert "c = 0, 0.0001, 0.001 s" in text and "--kelvin-voigt C" in text and "alone" in text


def test_table_row_and_delay_margin(text_run, reference_margin):
    status, out, err, _ = text_run
    assert status == 0 and err == ""
    lines = out.splitlines()
    assert lines[0].startswith("flexmodal loop: EI=3 N m^2, rho=0.21 kg/m, L=1 m, Im=0.1 kg m^2, m=0.15 kg")
    assert "Kelvin-Voigt c = 0.001 s" in lines[0] and "a row per law and c" not in lines[0]
    header = "\n".join(lines[:4])
    assert "both law outputs" in header and "delayed by the same h" in header
    assert "ZOH" in header and "fem:N, N = 4, 8" in header
    assert "tip rate: difference" in header and "backward difference of the sampled force-balance shear" in header
    rows = [ln for ln in lines if ln.startswith("| BoundaryPD/no-m |")]
    assert len(rows) == 1
    cells = [c.strip() for c in rows[0].strip("|").split("|")]
    assert cells[1] == "0.001"
    # zeta1 = c omega_1 / 2 for Kelvin-Voigt alone (docs/model.md §5.5), omega_1 from the exact frequencies
    zeta1 = 1e-3 * exact_frequencies(PAPER, 1)[0] / 2
    assert float(cells[2]) == pytest.approx(zeta1, abs=0.5 * 10 ** (math.floor(math.log10(zeta1)) - 2))
    # the delay margin [ms] to the printed digits
    printed = cells[3]
    ref_ms = 1e3 * reference_margin.delay
    assert 0 < ref_ms < math.inf
    digits = len(printed.split(".")[1]) if "." in printed else 0
    assert float(printed) == pytest.approx(ref_ms, abs=0.5 * 10**-digits + 1e-12)
    assert float(cells[4]) == pytest.approx(reference_margin.omega, rel=1e-3)
    assert cells[6] in ("yes", "no") and cells[7] == "not read"
    # the notes: one line per row, mechanism and sample-time note
    notes = [ln for ln in lines if ln.startswith("- ")]
    assert len(notes) == 1
    assert notes[0].startswith("- BoundaryPD/no-m, c = 0.001 s: " + reference_margin.mechanism)
    assert "sample time: " in notes[0] and "fem:4" in notes[0] and "fem:8" in notes[0]


def test_json_is_strict_and_complete(json_run, reference_margin):
    status, out, err, _ = json_run
    assert status == 0 and err == ""
    doc = _strict_loads(out)
    assert set(doc) >= {"params", "sizes", "rows"}
    assert doc["params"] == PAPER.with_(kelvin_voigt=1e-3).to_dict()
    assert doc["sizes"] == [4, 8] and doc["kelvin_voigt"] == [1e-3]
    assert len(doc["rows"]) == 1
    row = doc["rows"][0]
    fields = {"law", "kelvin_voigt", "zeta1", "delay_margin", "omega", "mechanism"}
    fields |= {"sample_time", "sample_converged", "sample_note", "tip_rate"}
    assert set(row) == fields
    assert row["law"] == "BoundaryPD/no-m" and row["kelvin_voigt"] == 1e-3
    assert row["delay_margin"] == pytest.approx(reference_margin.delay, rel=1e-9)
    assert row["zeta1"] == pytest.approx(1e-3 * exact_frequencies(PAPER, 1)[0] / 2, rel=1e-6)
    assert isinstance(row["sample_converged"], bool) and row["tip_rate"] == "not read"
    assert row["sample_time"] is None or row["sample_time"] == "inf" or row["sample_time"] >= 0


def test_out_files_match_stdout(text_run, json_run):
    _, out, _, d = text_run
    lines = out.splitlines(keepends=True)
    assert lines[-1] == f"wrote {d / 'loop.md'}, {d / 'loop.json'}\n"
    assert (d / "loop.md").read_text() == "".join(lines[:-1])
    # the text run's JSON is the --json run's (same table)
    _, jout, _, dj = json_run
    assert (dj / "loop.json").read_text() == jout
    assert _strict_loads((d / "loop.json").read_text()) == _strict_loads(jout)
    assert (dj / "loop.md").read_text() == (d / "loop.md").read_text()
    assert sorted(p.name for p in d.iterdir()) == ["loop.json", "loop.md"]  # no temporaries left


def test_kelvin_voigt_sweep_when_not_given(monkeypatch, tmp_path):
    # which constants reach implementation_table: the sweep without the flag, the one c with it
    seen = []

    def fake(p, laws=None, kelvin_voigt=(), sizes=(), theta_d=0.5):
        seen.append((p.kelvin_voigt, tuple(kelvin_voigt), tuple(sizes), tuple(laws)))
        return []

    monkeypatch.setattr(loop_cli, "implementation_table", fake)
    assert _run(["loop", "--law", "RBFNN"])[0] == 0
    assert _run(["loop", "--law", "RBFNN", "--kelvin-voigt", "0"])[0] == 0
    damped = PAPER.with_(kelvin_voigt=2e-4).to_file(tmp_path / "d.toml")
    assert _run(["loop", "--params", str(damped), "--sizes", "3,5,9"])[0] == 0
    assert seen == [
        (0.0, (0.0, 1e-4, 1e-3), (10, 20), ("RBFNN",)),
        (0.0, (0.0,), (10, 20), ("RBFNN",)),
        (2e-4, (2e-4,), (3, 5, 9), ("BoundaryPD", "BoundaryPD/no-m", "BoundaryPDRBF", "AdaptiveBoundary", "RBFNN")),
    ]


@pytest.mark.parametrize(
    "extra, match",
    [
        (["--law", "PD"], "--law: unknown law(s) 'PD'; the laws are BoundaryPD, BoundaryPD/no-m, BoundaryPDRBF"),
        (["--law", "RBFNN,RBFNN"], "--law names RBFNN more than once; the laws are BoundaryPD,"),
        (["--law", ""], "--law is empty"),
        (["--law", "RBFNN,,BoundaryPD"], "--law 'RBFNN,,BoundaryPD' has an empty entry"),
        (["--sizes", "8"], "--sizes '8': give at least two increasing integers >= 2"),
        (["--sizes", "8,4"], "--sizes '8,4': give at least two increasing integers >= 2"),
        (["--sizes", "1,4"], "--sizes '1,4': give at least two increasing integers >= 2"),
        (["--sizes", "4,4"], "--sizes '4,4'"),
        (["--sizes", "4,x"], "--sizes '4,x': 'x' is not an integer"),
        (["--sizes", "4,8.0"], "'8.0' is not an integer"),
        (["--sizes", "4,99999"], "fem:99999 exceeds the limit 4000"),
        (["--kelvin-voigt=-1e-3"], "--kelvin-voigt must be >= 0"),
        (["--kelvin-voigt", "nan"], "--kelvin-voigt must be finite"),
        (["--EI", "-3"], "EI must be > 0"),
    ],
)
def test_bad_input_exits_2_and_writes_nothing(tmp_path, extra, match):
    out = tmp_path / "o"
    t0 = time.perf_counter()
    status, stdout, err = _run(["loop", "--out", str(out)] + extra)
    assert time.perf_counter() - t0 < 5.0  # refused before any work
    assert status == 2
    assert err.startswith("flexmodal loop: error:") and match in err and "Traceback" not in err
    assert stdout == ""
    assert not out.exists()


def test_out_that_is_a_file_exits_2(tmp_path):
    f = tmp_path / "file"
    f.write_text("keep me")
    status, _, err = _run(ARGV + ["--out", str(f)])
    assert status == 2 and "must be a folder" in err
    assert f.read_text() == "keep me"
