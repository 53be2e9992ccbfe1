r"""The one system type every model is: linear dynamics with named inputs and measurements.

Full models (finite differences, finite elements) and reductions (assumed modes, Galerkin) are
:class:`SecondOrderSystem`

.. math::  M\ddot q + D\dot q + K q = B u, \qquad u = (\tau, F, p_1, p_2)

and balanced truncations are :class:`FirstOrderSystem` :math:`\dot x = Ax + Bu`. Both expose the
same named measurements, each a linear map :math:`y = C x + D_u u` of the state (and, only for a
tip shear defined by the payload's force balance, of the input), the same ``statespace()`` export
to python-control, and ``first_order()``, which is what simulations and analyses consume. So no
analysis or controller ever asks which discretization made its model.

Every model with shapes also has the same **field map** (docs/simulation.md §4): a
:class:`FieldMap` ``rows(x, derivative)`` with :math:`\partial_x^d y(x) = \Phi_d(x)\,q`, evaluated
by ``model.field(q, x, derivative=d)`` on both system types (and ``field_rate`` on the first-order
form, :math:`y_t = \Phi_d A x`). ``field_nodes`` names the grid on which the map is piecewise
polynomial (FD nodes, FE element ends), so that quadratures can be exact.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from flexmodal.damping import damped_modes, first_ratios, oscillatory
from flexmodal.deferred import deferred
from flexmodal.fields import DerivedField, FieldMap, PlainField, as_field_map
from flexmodal.params import Manipulator, check_count, check_hub, check_names, check_positions
from flexmodal.pymor_models import lti_model, second_order_model

control = deferred("control")  # python-control: imported on first use (flexmodal.deferred)

__all__ = [
    "INPUTS",
    "MEASUREMENTS",
    "DerivedField",
    "FieldMap",
    "FirstOrderSystem",
    "Model",
    "Output",
    "PlainField",
    "SecondOrderSystem",
    "as_field_map",
]

#: Named inputs, in this order in every B matrix.
INPUTS = ("tau", "F", "p1", "p2")

#: Named measurements of the models (docs/model.md §5). A model whose tip shear is the payload's force
#: balance (``fem_model(..., tip_shear="flux")`` and its reductions) has no ``lxxx_L_t``: that rate
#: involves the input's derivative, and the simulation engine folds it instead (docs/simulation.md §2).
MEASUREMENTS = (
    "theta",  # hub angle [rad]
    "theta_t",  # hub rate [rad/s]
    "yL",  # tip deflection y(L) [m]
    "yL_t",  # tip deformation rate y_t(L) [m/s]
    "lL",  # tip displacement l(L) = L theta + y(L) [m]
    "lL_t",  # its rate [m/s]
    "lxxx_L",  # tip shear l_xxx(L) = y_xxx(L) [1/m^2]: EI * lxxx_L is the force of the beam on the payload
    "lxxx_L_t",  # its rate [1/(m^2 s)]
    "lxx_0",  # hub curvature y_xx(0) [1/m]: EI * lxx_0 is the moment of the beam on the hub
)


@dataclass(frozen=True)
class Output:
    """One measurement row: y = cq q + cv qdot + ca qddot + du u (ca, du usually zero)."""

    cq: np.ndarray
    cv: np.ndarray
    ca: np.ndarray | None = None
    du: np.ndarray | None = None


def _dense(a) -> np.ndarray:
    return a.toarray() if sp.issparse(a) else np.asarray(a, dtype=float)


@runtime_checkable
class Model(Protocol):
    """What every simulable model offers (both system types below; docs/architecture.md).

    A model has parameters ``p``, a ``name``, the named ``inputs`` and measurements
    (``output_names``), a first-order form (what simulations and analyses consume), a
    python-control export and its natural frequencies. The PDE itself
    (:class:`flexmodal.PDEModel`) is not one: it is analysed exactly (closed-loop roots,
    frequency responses, zeros) but has no finite state to integrate, and ``simulate`` refuses it.
    """

    p: Manipulator
    name: str
    inputs: tuple

    @property
    def output_names(self) -> tuple: ...

    def first_order(self) -> FirstOrderSystem: ...

    def has(self, name: str) -> bool: ...

    def statespace(self, inputs=None, outputs=None): ...

    def natural_frequencies(self, n: int, hub: str = "free") -> np.ndarray: ...


class _Signals(ABC):
    """Shared behaviour of both system types: naming, python-control export, poles."""

    inputs: tuple = INPUTS

    if TYPE_CHECKING:  # a field of FirstOrderSystem, a property of SecondOrderSystem

        @property
        def output_names(self) -> tuple:
            """The model's measurements, in the order of its output rows."""
            ...

    @abstractmethod
    def first_order(self) -> FirstOrderSystem:
        """The first-order form x' = A x + B u, y = C x + D u (what simulations consume)."""

    def has(self, name: str) -> bool:
        return name in self.output_names

    @abstractmethod
    def _field_map(self) -> FieldMap | None:
        """The model's field map, or None (no shape)."""

    @property
    def has_field(self) -> bool:
        """Whether the states have a shape (a field map); False for balanced truncations."""
        return self._field_map() is not None

    @property
    def field_nodes(self) -> np.ndarray | None:
        """Positions [m] between which the field map is one polynomial, or None (smooth or no field)."""
        fmap = self._field_map()
        return None if fmap is None else fmap.nodes

    def statespace(self, inputs=None, outputs=None):
        """A ``control.StateSpace`` with the named inputs and measurements as labels.

        Parameters
        ----------
        inputs, outputs : str or sequence of str, optional
            Subsets of :data:`INPUTS` and of the model's measurements (default: all); a single
            string is one name. Empty, duplicated or unknown names raise ``ValueError``.
        """
        fo = self.first_order()
        inputs = list(INPUTS if inputs is None else check_names("inputs", inputs, INPUTS, "input"))
        # unknown measurements: KeyError from index(), as everywhere else
        outputs = list(fo.output_names if outputs is None else check_names("outputs", outputs, None, "measurement"))
        iu = [INPUTS.index(nm) for nm in inputs]
        iy = [fo.index(nm) for nm in outputs]
        return control.ss(
            fo.A,
            fo.B[:, iu],
            fo.C[iy],
            fo.D[np.ix_(iy, iu)],
            inputs=inputs,
            outputs=outputs,
            states=list(fo.state_names),
            name=fo.name,
        )

    def poles(self) -> np.ndarray:
        """Open-loop eigenvalues of the first-order form."""
        return np.linalg.eigvals(self.first_order().A)


@dataclass(frozen=True, eq=False)
class FirstOrderSystem(_Signals):
    r"""Linear system :math:`\dot x = Ax + Bu`, :math:`y = Cx + Du` with named signals.

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        Dense matrices; B has the columns of :data:`INPUTS`.
    output_names : tuple of str
    p : Manipulator
    name, description : str
    field_rows : FieldMap or None
        ``field_rows(x, derivative=0)`` returns the matrix mapping the state to the
        ``derivative``-th x-derivative of y at the positions x (a plain callable of x is wrapped
        by :func:`as_field_map`); None when the states have no shape (balanced truncation).
    energy_matrix : numpy.ndarray or None
        Q with energy = x'Qx/2 (kinetic plus potential), where the state has a physical meaning.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    output_names: tuple
    p: Manipulator
    name: str = "model"
    description: str = ""
    field_rows: Callable | None = None
    energy_matrix: np.ndarray | None = None
    state_names: tuple = ()

    def __post_init__(self):
        n = self.A.shape[0]
        object.__setattr__(self, "field_rows", as_field_map(self.field_rows))
        if not self.state_names:
            object.__setattr__(self, "state_names", tuple(f"x{i}" for i in range(n)))

    @property
    def n_states(self) -> int:
        return self.A.shape[0]

    def first_order(self) -> FirstOrderSystem:
        return self

    def index(self, name: str) -> int:
        try:
            return self.output_names.index(name)
        except ValueError:
            raise KeyError(f"model {self.name!r} has no measurement {name!r}; it has {self.output_names}") from None

    def row(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(C row, D row) of a measurement."""
        i = self.index(name)
        return self.C[i], self.D[i]

    def _field_map(self):
        return self.field_rows

    def _rows(self, x, derivative) -> np.ndarray:
        if self.field_rows is None:
            raise ValueError(
                f"model {self.name!r} has no field: its states have no shape "
                "(balanced truncation); reconstruct y(x, t) from a model with shapes"
            )
        return self.field_rows(check_positions("x", x, self.p.L), derivative)

    def field(self, x_state, x, derivative: int = 0) -> np.ndarray:
        r""":math:`\partial_x^d y` at the positions x for state(s) ``x_state`` (n_states,) or (n_states, n_t).

        ``derivative`` d = 0..3 (at most the field map's ``max_derivative``); ValueError for a
        model without a field.
        """
        return self._rows(x, derivative) @ np.asarray(x_state)

    def field_rate(self, x_state, x, derivative: int = 0) -> np.ndarray:
        r"""The time derivative :math:`\partial_x^d y_t = \Phi_d(x)\,A\,x` of :meth:`field`.

        Exact when the field does not depend on the input directly (:math:`\Phi_d B = 0`), as for
        every mechanical model (x = (q, qdot): the rows meet only q, B only qdot); otherwise
        ValueError, since the rate would need the input.
        """
        R = self._rows(x, derivative)
        RB = R @ self.B
        if np.any(np.abs(RB) > 1e-12 * max(1.0, float(np.abs(R).max()) * float(np.abs(self.B).max()))):
            raise ValueError(
                f"the field of model {self.name!r} responds to the input directly "
                "(field rows times B is not 0): its rate needs the input"
            )
        return (R @ self.A) @ np.asarray(x_state)

    def energy(self, x_state) -> np.ndarray:
        if self.energy_matrix is None:
            raise ValueError(f"model {self.name!r} has no physical energy")
        xs = np.asarray(x_state)
        if xs.ndim == 0 or xs.shape[0] != self.n_states:
            raise ValueError(
                f"x_state must have {self.n_states} rows (the states of {self.name!r}), got shape {xs.shape}"
            )
        return 0.5 * np.einsum("i...,ij,j...->...", xs, self.energy_matrix, xs)

    def to_pymor(self):
        r"""This model as a ``pymor.models.iosys.LTIModel`` :math:`\dot x = Ax + Bu`, :math:`y = Cx + Du`.

        Inputs ``tau, F, p1, p2`` and the outputs :attr:`output_names`, in these orders
        (:func:`flexmodal.from_pymor` restores the names; docs/reductions.md §8). Needs pyMOR
        (``pip install flexmodal[pymor]``).
        """
        return lti_model(self.A, self.B, self.C, self.D, name=self.name)

    def natural_frequencies(self, n: int, hub: str = "free") -> np.ndarray:
        """Nonzero open-loop frequencies |Im lambda| of A (rad/s), lowest first."""
        check_count("n", n, 1)
        if check_hub(hub) != "free":
            raise ValueError("a first-order model has no clamped-hub variant")
        lam = np.linalg.eigvals(self.A)
        w = np.sort(np.abs(lam.imag[lam.imag > 0]))
        return w[:n]

    def damping_ratios(self, n: int, hub: str = "free") -> np.ndarray:
        """Damping ratios -Re lambda/|lambda| of the ``n`` lowest oscillatory eigenvalues of A
        (:func:`flexmodal.damping.oscillatory`), lowest |lambda| first.
        """
        n = check_count("n", n, 1)
        if check_hub(hub) != "free":
            raise ValueError("a first-order model has no clamped-hub variant")
        return first_ratios(oscillatory(np.linalg.eigvals(self.A))[1], n, self.name)


@dataclass(frozen=True, eq=False)
class SecondOrderSystem(_Signals):
    r"""Linear mechanical model :math:`M\ddot q + D\dot q + Kq = Bu` with named signals.

    Attributes
    ----------
    M, D, K : numpy.ndarray or scipy.sparse matrix
        Symmetric; M positive definite, K positive semidefinite (one zero eigenvalue: the
        hub's rigid mode).
    B : numpy.ndarray
        (n_dof, 4), the generalized forces of ``tau, F, p1, p2``.
    outputs : mapping str -> Output
        The named measurements as linear maps of (q, qdot[, qddot, u]).
    p : Manipulator
    name, description : str
    field_map : FieldMap or None
        ``field_map(x, derivative=0)`` -> matrix :math:`\Phi_d` with :math:`\partial_x^d y(x) =
        \Phi_d q` (a plain callable of x is wrapped by :func:`as_field_map`).
    tip_shear : str
        How ``lxxx_L`` is measured (see each model's docstring).
    """

    M: Any  # a dense array or a scipy sparse matrix
    D: Any  # a dense array or a scipy sparse matrix
    K: Any  # a dense array or a scipy sparse matrix
    B: np.ndarray
    outputs: Mapping[str, Output]
    p: Manipulator
    name: str = "model"
    description: str = ""
    field_map: FieldMap | Callable | None = None
    tip_shear: str = "flux"
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "field_map", as_field_map(self.field_map))

    @property
    def n_dof(self) -> int:
        return self.M.shape[0]

    def _field_map(self) -> FieldMap | None:
        return as_field_map(self.field_map)  # already one since __post_init__: returned as it is

    @property
    def output_names(self) -> tuple:
        return tuple(self.outputs)

    # --- evaluation ----------------------------------------------------------------------
    def field(self, q, x, derivative: int = 0) -> np.ndarray:
        r""":math:`\partial_x^d y` at positions ``x`` for q of shape (n_dof,) or (n_dof, n_t).

        ``derivative`` d = 0..3 (at most the field map's ``max_derivative``: 1 for the FD nodal
        field, whose higher derivatives vanish inside the segments). The rate is ``field(qdot, x)``.
        """
        if self.field_map is None:
            raise ValueError(f"model {self.name!r} has no field")
        return self.field_map(check_positions("x", x, self.p.L), derivative) @ np.asarray(q)

    def energy(self, q, qdot) -> np.ndarray:
        r"""Kinetic plus potential energy :math:`\tfrac12\dot q^T M\dot q + \tfrac12 q^T K q` [J]."""
        q, qdot = np.asarray(q, dtype=float), np.asarray(qdot, dtype=float)
        if q.shape != qdot.shape or q.ndim == 0 or q.shape[0] != self.n_dof:
            raise ValueError(
                f"q and qdot must have {self.n_dof} rows (the degrees of freedom of {self.name!r}), "
                f"got shapes {q.shape} and {qdot.shape}"
            )
        Mq, Kq = self.M @ qdot, self.K @ q
        return 0.5 * (np.sum(qdot * Mq, axis=0) + np.sum(q * Kq, axis=0))

    def measure(self, name: str, q, qdot) -> np.ndarray:
        """A measurement from (q, qdot); only for measurements without acceleration/input terms."""
        out = self.outputs[name]
        if out.ca is not None or out.du is not None:
            raise ValueError(f"{name!r} of {self.name!r} depends on the input; use first_order()")
        return out.cq @ np.asarray(q) + out.cv @ np.asarray(qdot)

    # --- eigenstructure --------------------------------------------------------------------
    def _constrained(self, hub: str):
        """(M, D, K) on the subspace theta = 0 for the clamped hub, else unchanged."""
        if hub == "free":
            return self.M, self.D, self.K
        ctheta = self.outputs["theta"].cq
        nz = np.flatnonzero(ctheta)
        if len(nz) == 1:
            keep = np.setdiff1d(np.arange(self.n_dof), nz)
            sel = lambda a: a[keep][:, keep] if not sp.issparse(a) else sp.csr_matrix(a)[keep][:, keep]
            return sel(self.M), sel(self.D), sel(self.K)
        T = sla.null_space(ctheta[None, :])
        return tuple(T.T @ _dense(a) @ T for a in (self.M, self.D, self.K))

    def damping_ratios(self, n: int, hub: str = "free") -> np.ndarray:
        """Damping ratios of the ``n`` lowest oscillatory modes (docs/model.md §5.5).

        From the complex eigenvalues of the damped model (:func:`flexmodal.damping.damped_modes`),
        ordered by their natural frequency |lambda|; real eigenvalues (the rigid mode, overdamped
        modes) have none. ``hub="clamped"`` constrains theta = 0. Dense, n_dof <= 2000.
        """
        n = check_count("n", n, 1)
        M, D, K = self._constrained(check_hub(hub))
        return first_ratios(damped_modes(M, D, K)[1], n, self.name)

    def natural_frequencies(self, n: int, hub: str = "free") -> np.ndarray:
        """The first ``n`` nonzero natural frequencies [rad/s] of the undamped model (K, M): D,
        physical or numerical damping, is left out (:meth:`damping_ratios` gives its ratios).

        ``hub="clamped"`` constrains theta = 0. Dense ``eigh`` for small models, sparse
        shift-invert ``eigsh`` for large ones.
        """
        n = check_count("n", n, 1)
        M, _, K = self._constrained(check_hub(hub))
        ndof = M.shape[0]
        if n > ndof - (1 if hub == "free" else 0):
            raise ValueError(f"n = {n} exceeds the {ndof} degrees of freedom of {self.name!r}")
        scale = self.p.omega0**2
        try:
            if ndof <= 300 or n + 2 >= ndof // 2:
                lam = sla.eigh(_dense(K), _dense(M), eigvals_only=True)
            else:
                k = min(n + 1, ndof - 2)
                lam = spla.eigsh(
                    sp.csc_matrix(K),
                    k=k,
                    M=sp.csc_matrix(M),
                    sigma=-1e-2 * scale,
                    which="LM",
                    return_eigenvectors=False,
                )
                lam = np.sort(lam)
        except (np.linalg.LinAlgError, spla.ArpackError) as exc:
            raise ValueError(
                f"the eigenproblem of {self.name!r} is not resolved in double precision for mass ratios "
                f"m/(rho L) = {self.p.mass_ratio:.3g}, Im/(rho L^3) = {self.p.inertia_ratio:.3g} ({exc}); "
                "flexmodal.exact_frequencies handles any ratio"
            ) from None
        # the free hub has exactly one rigid mode: drop it by position, not by a threshold (a heavy hub
        # and payload put the slowest elastic mode at lambda^4 = 3 (1/mu + 1/iota), far below any cutoff)
        lam = lam[1:] if hub == "free" else lam
        return np.sqrt(np.maximum(lam[:n], 0.0))

    def to_pymor(self):
        r"""This model as a ``pymor.models.iosys.SecondOrderModel``.

        .. math::  M\ddot q + D\dot q + Kq = Bu, \qquad y = C_p q + C_v\dot q + D_u u

        with the measurements' acceleration terms eliminated as in :meth:`first_order` (the
        force-balance tip shear becomes a feedthrough :math:`D_u`). Inputs ``tau, F, p1, p2``
        and the outputs :attr:`output_names`, in these orders (:func:`flexmodal.from_pymor`
        restores the names; docs/reductions.md §8). Needs pyMOR (``pip install flexmodal[pymor]``).
        """
        fo, n = self.first_order(), self.n_dof
        return second_order_model(self.M, self.D, self.K, self.B, fo.C[:, :n], fo.C[:, n:], fo.D, name=self.name)

    # --- first-order form ------------------------------------------------------------------
    def first_order(self) -> FirstOrderSystem:
        r"""The state-space form with :math:`x = (q, \dot q)`.

        :math:`A = \begin{pmatrix}0 & I\\ -M^{-1}K & -M^{-1}D\end{pmatrix}`; accelerations in a
        measurement are replaced by :math:`M^{-1}(Bu - D\dot q - Kq)`.
        """
        if "fo" in self._cache:
            return self._cache["fo"]
        n = self.n_dof
        M, D, K = _dense(self.M), _dense(self.D), _dense(self.K)
        cho = sla.cho_factor(M)
        MiK, MiD, MiB = (sla.cho_solve(cho, a) for a in (K, D, self.B))
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-MiK, -MiD]])
        Bx = np.vstack([np.zeros((n, len(INPUTS))), MiB])
        names = tuple(self.outputs)
        C = np.zeros((len(names), 2 * n))
        Dm = np.zeros((len(names), len(INPUTS)))
        for i, nm in enumerate(names):
            o = self.outputs[nm]
            C[i, :n], C[i, n:] = o.cq, o.cv
            if o.ca is not None:
                C[i, :n] -= o.ca @ MiK
                C[i, n:] -= o.ca @ MiD
                Dm[i] += o.ca @ MiB
            if o.du is not None:
                Dm[i] += o.du
        fmap = self._field_map()
        rows = None if fmap is None else _PadField(fmap, n)
        Q = sla.block_diag(K, M)
        states = tuple(f"q{i}" for i in range(n)) + tuple(f"qd{i}" for i in range(n))
        fo = FirstOrderSystem(A, Bx, C, Dm, names, self.p, self.name, self.description, rows, Q, states)
        self._cache["fo"] = fo
        return fo


@dataclass(frozen=True)
class _PadField(DerivedField):
    """Field rows of a second-order model extended by zeros for the velocity half of the state."""

    fmap: FieldMap
    n: int

    def evaluate(self, x, derivative):
        Phi = self.fmap(x, derivative)
        return np.hstack([Phi, np.zeros_like(Phi)])
