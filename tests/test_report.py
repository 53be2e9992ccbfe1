"""report.md is true to its run: rendered from the run's scenario and summaries, every statement
that depends on the reference, the run length, the grid, the models or ``--quick`` is the run's.

The reports are rendered from recorded summaries (fast); one slow test renders them from real
quick runs.
"""

from __future__ import annotations

import math
import re

import pytest

from flexmodal.params import PAPER
from flexmodal.reference import parse_reference
from flexmodal.reproduce import CONTROLLERS, faster_check, run, scenario, table2_rows
from flexmodal.reproduce.report import paper_findings, render_report, table2_markdown

#: Phrases that only a step reference makes true, and phrases that only a moving one does.
STEP_ONLY = ("kp·θd", "step's initial torque")
MOVING_ONLY = ("starts at rest", "θd(0) = 0", "measure the reference")
REFERENCES = ("step", "quintic:6.6", "filtered:1")


@pytest.fixture(scope="module")
def findings():
    return paper_findings(PAPER)


def _summaries(scn, settle=5.5, fail=None, never=None):
    """Recorded-style summaries of every (law, model) run of ``scn``: ``fail`` is a (law, spec)
    that failed, ``never`` a law whose runs never settled.
    """
    out = []
    for k, law in enumerate(CONTROLLERS):
        for j, m in enumerate(scn.models):
            head = {"controller": law, "spec": m.spec, "model": m.name or m.spec, "role": m.role}
            if (law, m.spec) == fail:
                out.append({**head, "method": m.method, "error": "simulation diverged at t = 0.839 s"})
                continue
            rt = math.inf if law == never else settle + 0.05 * k + 0.001 * j
            out.append(
                {
                    **head,
                    "method": "explicit" if m.method == "explicit" else "etdrk4",
                    "path": f"runs/{law}__{j}.npz",
                    "metrics": {
                        "response_time": rt,
                        "max_deformation_rate": -(0.03 + 0.01 * k),
                        "mean_F": 0.4 + 0.01 * k,
                        "mean_tau": -(0.4 + 0.01 * k),
                        "peak_tip_deflection": 0.1,
                        "final_error": 7e-3,
                    },
                    "details": {"initial_torque": 30.0 if scn.kind == "step" else 0.0, "t_max_deformation_rate": 0.03},
                }
            )
    return out


def _render(scn, summaries, findings):
    rows = table2_rows(summaries)
    faster = faster_check([r for r in rows if r.get("response_time") is not None])
    figs = [f"fig{k}_{c}.png" for c in CONTROLLERS for k in (3, 4, 5, 6, 7)]
    return render_report(scn, summaries, figs, table2_markdown(rows, faster, scn), PAPER, findings)


def _sections(text) -> dict:
    parts = re.split(r"^## ", text, flags=re.M)
    return {"head": parts[0], **{p.splitlines()[0]: p for p in parts[1:]}}


def check_report(text: str, scn) -> None:
    """Assert that ``text`` is true to ``scn`` (raises AssertionError naming what is not)."""
    assert not re.search(r"[{}]", text), f"unformatted placeholder: {re.search(r'.{0,40}[{}].{0,40}', text)[0]!r}"
    for v in re.findall(r"t_final = ([0-9.eE+-]+) s", text):
        assert float(v) == scn.t_final, f"states t_final = {v} s, the run's is {scn.t_final:g} s"
    assert re.findall(r"t_final = ([0-9.eE+-]+) s", text), "t_final is not stated"
    refs = re.findall(r"`--reference ([^`]+)`", text)
    assert refs and set(refs) == {scn.reference}, f"states --reference {refs}, the run's is {scn.reference!r}"
    grids = re.findall(r"grid `([a-z]+)`", text)
    assert grids and set(grids) == {scn.grid}, f"states grid {grids}, the run's is {scn.grid!r}"
    full = re.findall(r"Full model `([^`]+)`", text)
    assert full and set(full) == {scn.full.name or scn.full.spec}, f"states full model {full}"
    describe = scn.theta_d().describe()
    assert describe in text, f"the reference {describe!r} is not stated"
    secs = _sections(text)
    body = "\n".join(v for k, v in secs.items() if k != "head")
    for other in REFERENCES:
        d = parse_reference(other, 0.5).describe()
        if d not in describe:
            assert d not in body, f"the report describes the reference {d!r}, the run's is {describe!r}"
    for phrase in STEP_ONLY if scn.kind != "step" else MOVING_ONLY:
        assert phrase not in text, f"{phrase!r} presumes another reference than {scn.reference!r}"
    errors = secs["Errors in the paper that flexmodal found"]
    assert "|" not in errors, "the errors section holds a table"
    assert all(f"\n{k}. " in errors for k in (1, 2, 3, 4)), "the errors section does not list the four errors"
    assert ("Quick run (`--quick`)" in text) == scn.quick, "the report misstates whether the run was quick"
    for change in scn.quick_changes:
        assert change in text, f"quick's change {change!r} is not stated"
    if scn.full.spec.endswith("/node"):
        assert "node-shear closure" in secs["head"] and "node-shear closure" in secs["Table 2, ours against the paper"]
    ends_early = "ends before the reference does" in text
    assert ends_early == (scn.reference_end > scn.t_final), "the report misstates whether the reference finished"


@pytest.mark.parametrize("quick", [False, True])
@pytest.mark.parametrize("reference", REFERENCES)
def test_report_is_true_to_its_scenario(findings, reference, quick):
    scn = scenario(quick=quick, reference=reference, p=PAPER)
    text = _render(scn, _summaries(scn), findings)
    check_report(text, scn)
    if reference == "step":
        assert "kp·θd = 60 × 0.5 = 30 N·m" in text
    else:
        assert "starts at rest" in text and f"{scn.reference_end:.3g} s" in text
    if quick:
        assert scn.t_final == math.ceil(scn.reference_end + 6.0) and scn.full.spec == "fd:20/node"
        assert "besides the full model only `galerkin:6` runs" in text
    else:
        assert scn.t_final == 20.0 and scn.full.spec == "fd:100/node" and "A full run (no `--quick`)" in text


def test_report_of_a_run_cut_before_the_reference_ends(findings):
    scn = scenario(quick=True, reference="quintic:6.6", t_final=4.0, p=PAPER)
    assert scn.quick_changes == (
        "the full model is `fd:20/node` (`--grid coarse`) instead of the paper's grid `fd:100/node`",
        "besides the full model only `galerkin:6` runs (the default run also runs `fd:10/node` on the explicit "
        "leapfrog, `amm:2`, `amm:4`)",
    )  # t_final given: quick does not change it
    text = _render(scn, _summaries(scn, never="RBFNN"), findings)
    check_report(text, scn)
    assert "ends before the reference does" in text and "RBFNN never settled" in text


def test_report_lists_failed_runs_and_says_when_no_full_run_completed(findings):
    scn = scenario(reference="step", p=PAPER)
    s = _summaries(scn, fail=("RBFNN", "fd:10/node"))
    text = _render(scn, s, findings)
    check_report(text, scn)
    assert "## Runs that did not complete (1 of 15)" in text and "RBFNN on fd:10/node (explicit)" in text
    failed = [{**x, "error": "refused"} for x in s]
    for x in failed:
        x.pop("metrics", None)
    text = _render(scn, failed, findings)
    assert "No run on the full model `fd:100/node` completed" in text and "kp·θd" not in text


@pytest.mark.parametrize(
    "corrupt, message",
    [
        (lambda t: t.replace("t_final = 13 s", "t_final = {t_final:g} s", 1), "placeholder"),
        (lambda t: t.replace("t_final = 13 s", "t_final = 4 s", 1), "t_final"),
        (lambda t: t.replace("`--reference quintic:6.6`", "`--reference step`", 1), "--reference"),
        (lambda t: t.replace("grid `coarse`", "grid `paper`", 1), "grid"),
        (lambda t: t + "\nThe paper's initial torque is kp·θd = 30 N·m.\n", "presumes"),
        (lambda t: t.replace("1. **The stated grid", "| a | table |\n1. **The stated grid", 1), "table"),
        (lambda t: t.replace("Quick run (`--quick`)", "Quick", 1), "quick"),
    ],
)
def test_the_check_catches_a_report_untrue_to_its_run(findings, corrupt, message):
    scn = scenario(quick=True, reference="quintic:6.6", p=PAPER)
    text = _render(scn, _summaries(scn), findings)
    check_report(text, scn)
    with pytest.raises(AssertionError, match=re.escape(message)):
        check_report(corrupt(text), scn)


@pytest.mark.slow
@pytest.mark.parametrize("reference", ["step", "quintic:6.6"])
def test_reports_of_real_quick_runs(tmp_path, reference):
    res = run(str(tmp_path), quick=True, reference=reference, progress=False)
    scn = res["scenario"]
    check_report((tmp_path / "report.md").read_text(), scn)
    full = [s for s in res["summaries"] if s["spec"] == scn.full.spec]
    assert len(full) == 3 and all(math.isfinite(s["metrics"]["response_time"]) for s in full)
