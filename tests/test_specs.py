"""Model spec strings: every option parsed or refused, in any order (flexmodal.specs)."""

import pytest

from flexmodal import PAPER
from flexmodal.controllers import LAWS, BoundaryPD, build_controller
from flexmodal.specs import build_model, parse_spec, spec_family


@pytest.mark.parametrize(
    "spec, kind, size, kwargs, family",
    [
        ("pde", "pde", 0, {}, "pde"),
        (" PDE ", "pde", 0, {}, "pde"),
        ("fd:20", "fd", 20, {}, "fd:{n}"),
        ("fd:20/flux", "fd", 20, {"tip_shear": "flux"}, "fd:{n}"),
        ("fd:20/node", "fd", 20, {"tip_shear": "node"}, "fd:{n}/node"),
        ("fd:20/visc/node", "fd", 20, {"tip_shear": "node", "viscosity": "auto"}, "fd:{n}/node/visc"),
        ("fd:20/node/visc", "fd", 20, {"tip_shear": "node", "viscosity": "auto"}, "fd:{n}/node/visc"),
        ("fem:8/element", "fem", 8, {"tip_shear": "element"}, "fem:{n}/element"),
        ("amm:4/clamped-mass", "amm", 4, {"basis": "clamped-mass"}, "amm:{n}/clamped-mass"),
        ("galerkin:6/pinned-free", "galerkin", 6, {"basis": "pinned-free"}, "galerkin:{n}/pinned-free"),
        ("balanced:8", "balanced", 8, {}, "balanced:{n}"),
    ],
)
def test_specs_parse_every_option(spec, kind, size, kwargs, family):
    s = parse_spec(spec)
    assert (s.kind, s.size, dict(s.kwargs), s.family) == (kind, size, kwargs, family)
    assert spec_family(spec) == family


def test_options_reach_the_model_in_any_order():
    a, b = build_model("fd:20/flux/visc", PAPER), build_model("fd:20/visc/flux", PAPER)
    assert a.name == b.name == build_model("fd:20/visc", PAPER).name
    assert "viscosity" in a.description and a.D is not None
    node = build_model("fd:20/visc/node", PAPER)
    assert node.name.startswith("fd:20/node") and "viscosity" in node.description
    # the default closure is the payload's force balance (second order); /node the literature's
    assert build_model("fd:20", PAPER).name == "fd:20"
    assert "lxxx_L_t" in node.outputs and "lxxx_L_t" not in build_model("fd:20", PAPER).outputs


@pytest.mark.parametrize(
    "spec, message",
    [
        ("fd:100/flux/visc/xyz", "unknown option '/xyz' for fd; allowed: /flux, /node, /visc"),
        ("fd:20/node/flux", "option /flux conflicts with /node"),
        ("fd:20/visc/visc", "option /visc is given twice"),
        ("pde:3", "'pde' is the PDE itself and takes no size"),
        ("pde/visc", "takes no size and no options"),
        ("balanced:8/xyz", "unknown option '/xyz' for balanced; allowed: none"),
        ("fem:", "fem needs a size"),
        ("fd:abc", "is not an integer"),
        ("xyz:3", "unknown model kind 'xyz'"),
        ("fd100", "model spec must look like"),
        ("galerkin:4/clamped-free", "unknown option '/clamped-free' for galerkin"),
    ],
)
def test_bad_specs_name_the_option_and_the_allowed_ones(spec, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        parse_spec(spec)


def test_spec_must_be_a_string():
    with pytest.raises(TypeError, match="model spec must be a string"):
        parse_spec(None)


def test_one_registry_of_laws():
    assert set(LAWS) == {"JointPD", "BoundaryPD", "BoundaryPDRBF", "AdaptiveBoundary", "RBFNN"}
    law = build_controller("BoundaryPD", kp=10, tip_rate_term=False)
    assert law == BoundaryPD(10, 30, 20, tip_rate_term=False)
    with pytest.raises(ValueError, match="unknown law 'PD'; known laws: JointPD, BoundaryPD"):
        build_controller("PD")
    with pytest.raises(TypeError, match="its gains are kp, kd, k, tip_rate_term"):
        build_controller("BoundaryPD", kq=1)
    with pytest.raises(ValueError, match="kp"):
        build_controller("BoundaryPD", kp=-1)
