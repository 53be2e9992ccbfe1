r"""Observer-based state feedback designed on a (reduced) model: modal LQR plus a Kalman or
Luenberger observer (docs/controllers.md eq. (C7), docs/spillover.md).

.. math::

    u = -K(\hat x - \hat x_d), \qquad
    \dot{\hat x} = A\hat x + Bu + L\,(y - C\hat x - Du)

with :math:`(A, B, C, D)` the design model's state space restricted to the chosen inputs and
measurements, K from ``control.lqr`` and L from ``control.lqe``. Closed on a model with more
modes than the design model, the residual modes are excited through B (control spillover) and
seen through C (observation spillover).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from flexmodal.controllers.backend import NUMPY
from flexmodal.controllers.base import Controller
from flexmodal.deferred import deferred
from flexmodal.params import Manipulator, check_model, check_names, check_positive

control = deferred("control")  # python-control: imported on first use (flexmodal.deferred)

__all__ = ["ObserverLQR", "design_lqg"]


@dataclass(frozen=True, eq=False)
class ObserverLQR(Controller):
    """Dynamic output feedback u = -K (x_hat - x_hat_d) with a full-order observer."""

    A: np.ndarray = field(kw_only=True)
    B: np.ndarray = field(kw_only=True)
    C: np.ndarray = field(kw_only=True)
    D: np.ndarray = field(kw_only=True)
    K: np.ndarray = field(kw_only=True)
    L: np.ndarray = field(kw_only=True)
    x_ref: np.ndarray = field(kw_only=True)  # design-model state at theta = 1 rad, at rest
    inputs: tuple = ("tau",)
    outputs: tuple = ("lL",)
    design_name: str = ""
    law = "observer-lqr"

    def __post_init__(self):
        n = self.A.shape[0]
        for nm, shape in (
            ("B", (n, len(self.inputs))),
            ("C", (len(self.outputs), n)),
            ("K", (len(self.inputs), n)),
            ("L", (n, len(self.outputs))),
        ):
            if np.shape(getattr(self, nm)) != shape:
                raise ValueError(f"{nm} must have shape {shape}, got {np.shape(getattr(self, nm))}")
        for nm in self.inputs:
            if nm not in ("tau", "F"):
                raise ValueError(f"inputs must be 'tau' and/or 'F', got {nm!r}")
        object.__setattr__(self, "state_names", tuple(f"xhat_{i}" for i in range(n)))

    def gains(self, p: Manipulator) -> dict:
        """None: the whole law is the observer and its state feedback (the nonlinear hooks)."""
        return {}

    def nl_reads(self):
        return tuple(self.outputs)

    def _u(self, xi, theta_d, xp):
        xh = xp.stack(xi)
        ref = xp.column(self.x_ref * 1.0, xh)
        return -xp.matvec(self.K, xh - ref * theta_d)

    def nl_output(self, xi, y, theta_d, p: Manipulator, xp=NUMPY):
        u = self._u(xi, theta_d, xp)
        tau = u[self.inputs.index("tau")] if "tau" in self.inputs else 0.0
        F = u[self.inputs.index("F")] if "F" in self.inputs else 0.0
        return tau, F, 0.0

    def nl_state_derivative(self, xi, y, theta_d, p: Manipulator, xp=NUMPY):
        xh = xp.stack(xi)
        u = self._u(xi, theta_d, xp)
        ym = xp.stack([y[nm] for nm in self.outputs])
        innov = ym - xp.matvec(self.C, xh) - xp.matvec(self.D, u)
        return xp.matvec(self.A, xh) + xp.matvec(self.B, u) + xp.matvec(self.L, innov)

    def describe(self):
        return {
            "controller": "ObserverLQR",
            "design": self.design_name,
            "inputs": list(self.inputs),
            "outputs": list(self.outputs),
            "n_states": self.n_states,
        }


def design_lqg(
    design_model,
    inputs=("tau",),
    outputs=("lL",),
    q_theta=100.0,
    q_rate=1.0,
    r=1.0,
    process_noise=1.0,
    sensor_noise=1e-4,
) -> ObserverLQR:
    r"""Modal LQR plus Kalman observer on ``design_model`` (docs/spillover.md eq. (S1)).

    LQR weights: :math:`Q = C_z^T \mathrm{diag}(q_\theta, q_{rate}) C_z + 10^{-6} I` on
    :math:`z = (\theta, \dot l(L))`, :math:`R = r I`. Kalman: process noise on the inputs with
    intensity ``process_noise``, sensor noise ``sensor_noise`` on each measurement.
    """
    fo = check_model(design_model, "design_model").first_order()
    inputs = check_names("inputs", inputs, ("tau", "F"), "control input")
    outputs = check_names("outputs", outputs, None, "measurement")
    for nm, v in (("q_theta", q_theta), ("r", r), ("process_noise", process_noise), ("sensor_noise", sensor_noise)):
        check_positive(nm, v)
    check_positive("q_rate", q_rate, allow_zero=True)
    iu = [("tau", "F", "p1", "p2").index(nm) for nm in inputs]
    iy = [fo.index(nm) for nm in outputs]
    A, B = fo.A, fo.B[:, iu]
    C, D = fo.C[iy], fo.D[np.ix_(iy, iu)]
    Cz = np.vstack([fo.C[fo.index("theta")], fo.C[fo.index("lL_t")]])
    Q = Cz.T @ np.diag([q_theta, q_rate]) @ Cz + 1e-6 * np.eye(A.shape[0])
    Q = 0.5 * (Q + Q.T)  # exactly symmetric (control.lqr checks)
    K, _, _ = control.lqr(A, B, Q, r * np.eye(len(iu)))
    Lg, _, _ = control.lqe(A, B, C, process_noise * np.eye(len(iu)), sensor_noise * np.eye(len(iy)))
    # rigid configuration theta = 1 at rest
    Mx = np.vstack([A, fo.C[fo.index("theta")]])
    rhs = np.zeros(Mx.shape[0])
    rhs[-1] = 1.0
    x_ref = np.linalg.lstsq(Mx, rhs, rcond=None)[0]
    return ObserverLQR(
        A=A,
        B=B,
        C=C,
        D=D,
        K=np.asarray(K),
        L=np.asarray(Lg),
        x_ref=x_ref,
        inputs=tuple(inputs),
        outputs=tuple(outputs),
        design_name=fo.name,
    )
