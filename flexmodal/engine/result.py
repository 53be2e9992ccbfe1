"""Simulation results: named signals, plant and controller states, the field y(x, t) and its
derivatives, metrics, plots, files (docs/simulation.md §4).
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from flexmodal.deferred import deferred
from flexmodal.io import atomic_write, to_jsonable, write_npz
from flexmodal.params import DAMPING, check_positions
from flexmodal.system import FirstOrderSystem

plt = deferred("matplotlib.pyplot")  # for Result.plot only: imported on first use (flexmodal.deferred)

__all__ = ["SETTLING_BAND", "ControllerRecord", "Result", "load_result", "settling_time"]

#: The response time is the first time after which |theta - theta_d| stays within this fraction of
#: |theta_d| (the 2 % band).
SETTLING_BAND = 0.02

#: Inputs a law's linear gains act on (docs/controllers.md): ``gains[input][signal]``.
_LAW_INPUTS = ("tau", "F")


def settling_time(t, theta, final: float, band: float = SETTLING_BAND) -> float:
    """First time [s] after which |theta - final| <= band |final| holds to the end (band itself
    for final = 0); 0 if always, inf if never.
    """
    t, theta = np.asarray(t), np.asarray(theta)
    out = np.abs(theta - final) > (band * abs(final) if final != 0 else band)
    if out[-1]:
        return float("inf")
    return float(t[np.flatnonzero(out)[-1] + 1]) if out.any() else 0.0


@dataclass(frozen=True)
class ControllerRecord:
    """What a run records of its control law (``Result.controller``).

    Attributes
    ----------
    name : str
        The law's class name (for display only; recognise a law by ``law``).
    law : str or None
        :attr:`flexmodal.controllers.Controller.law`, e.g. ``"boundary-pd"`` for eq. (C1) of
        docs/controllers.md; None for a file written before laws recorded their kind.
    parameters : dict
        The law's parameters by name (``kp``, ``kd``, ``k``, ``learning_rate``, ...), as its
        ``describe()`` gives them.
    gains : dict
        The linear gains ``{input: {signal: value}}`` with input ``"tau"`` or ``"F"`` (the part
        :math:`G(y - y_d)` of docs/controllers.md), evaluated for the run's parameters; empty for an
        old file.
    state_names : tuple of str
        The law's own states (their signals are ``Result.controller_states``).
    linear : bool or None
        The law has no nonlinear/adaptive part (None for an old file).
    """

    name: str
    law: str | None
    parameters: Mapping
    gains: Mapping
    state_names: tuple = ()
    linear: bool | None = None

    @classmethod
    def of(cls, controller, p) -> ControllerRecord:
        """The record of ``controller`` (a :class:`flexmodal.controllers.Controller`) on parameters ``p``."""
        desc = dict(controller.describe())
        name = desc.pop("controller", type(controller).__name__)
        gains: dict[str, dict[str, float]] = {inp: {} for inp in _LAW_INPUTS}
        for (inp, sig), v in controller.gains(p).items():
            gains[inp][sig] = float(v)
        return cls(name, controller.law, desc, gains, tuple(controller.state_names), bool(controller.is_linear))

    @classmethod
    def from_dict(cls, d: Mapping) -> ControllerRecord:
        """Inverse of :meth:`to_dict`; a plain ``describe()`` dict (old files) gives law = None."""
        d = dict(d)
        if "parameters" not in d:  # a describe() dict: {"controller": name, **parameters}
            name = d.pop("controller", "?")
            return cls(name, None, d, {}, (), None)
        return cls(
            d["name"],
            d.get("law"),
            dict(d["parameters"]),
            {k: dict(v) for k, v in d["gains"].items()},
            tuple(d.get("state_names", ())),
            d.get("linear"),
        )

    def to_dict(self) -> dict:
        return to_jsonable(
            {
                "name": self.name,
                "law": self.law,
                "parameters": dict(self.parameters),
                "gains": {k: dict(v) for k, v in self.gains.items()},
                "state_names": list(self.state_names),
                "linear": self.linear,
            }
        )

    def gain(self, inp: str, signal: str) -> float:
        """The linear gain from ``signal`` to ``inp`` (0 when the law has none)."""
        return float(self.gains.get(inp, {}).get(signal, 0.0))


@dataclass
class Result:
    """A closed-loop run.

    Attributes
    ----------
    t : numpy.ndarray
        Time grid [s].
    signals : dict
        Every measurement of the model, the inputs ``tau, F, p1, p2``, the controller's states and
        estimates (``p1_hat, p2_hat`` for RBF laws), ``e = theta - theta_d``,
        ``u_alpha = lL_t - lxxx_L`` and ``energy`` (kinetic plus potential, where defined).
    theta_d : float
    meta : dict
        Parameters, controller, model, method, dt, versions.
    t_frames, field_x, field_y : numpy.ndarray
        Stored deflection frames y(x, t) on a grid (for plots and saved results).
    states : numpy.ndarray or None
        The plant's state at the frame times, shape (len(t_frames), n_states) (for a mechanical
        model x = (q, qdot)); None for a file written before results kept it.
        ``states`` and ``field_y`` may be given as callables without arguments: they are then
        evaluated on first access (a simulation's frames, from its dense output).
    state_names : tuple of str
        Names of the plant states (the model's ``state_names``).
    model : FirstOrderSystem or None
        The simulated plant (first-order form); its field map gives :meth:`field` and
        :meth:`field_rate`. A loaded result has it only if ``load_result(path, model=...)`` got it.
    controller : ControllerRecord or None
        The law (kind, parameters, gains, states); made from ``meta["controller"]`` when not given.
    """

    t: np.ndarray
    signals: dict
    theta_d: float
    meta: dict
    t_frames: np.ndarray
    field_x: np.ndarray
    field_y: np.ndarray
    states: np.ndarray | None = None
    state_names: tuple = ()
    model: FirstOrderSystem | None = field(default=None, repr=False)
    controller: ControllerRecord | None = None

    def __post_init__(self):
        if self.controller is None and isinstance(self.meta.get("controller"), Mapping):
            self.controller = ControllerRecord.from_dict(self.meta["controller"])
        if not callable(self._deferred.get("states")):
            self._check_states()

    def _check_states(self):
        states = self.__dict__.get("_states")
        if states is None:
            return
        if states.ndim != 2 or states.shape[0] != len(self.t_frames):
            raise ValueError(
                f"states must have shape (len(t_frames) = {len(self.t_frames)}, n_states), got {states.shape}"
            )
        if self.model is not None and self.model.n_states != states.shape[1]:
            raise ValueError(f"model {self.model.name!r} has {self.model.n_states} states, the run {states.shape[1]}")

    @property
    def _deferred(self) -> dict:
        return self.__dict__.setdefault("_pending", {})

    def _resolve(self, name):
        pending = self._deferred
        if name in pending:
            value = pending.pop(name)()
            self.__dict__["_" + name] = None if value is None else np.asarray(value, dtype=float)
            if name == "states":
                self._check_states()
        return self.__dict__.get("_" + name)

    def __getstate__(self):  # pickled (a worker's result): the deferred arrays evaluated first
        for name in list(self._deferred):
            self._resolve(name)
        return self.__dict__

    def _defer(self, name, value):
        self._deferred.pop(name, None)
        if callable(value):
            self._deferred[name] = value
            self.__dict__["_" + name] = None
        else:
            self.__dict__["_" + name] = None if value is None else np.asarray(value, dtype=float)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(f"no signal {name!r}; signals are {sorted(self.signals)}") from None

    def __contains__(self, name):
        return name in self.signals

    @property
    def names(self):
        return tuple(self.signals)

    @property
    def controller_states(self) -> np.ndarray:
        """The law's states on the full time grid, shape (len(t), n_xi), in ``controller.state_names`` order."""
        names = self.controller.state_names if self.controller is not None else ()
        if not names:
            return np.zeros((len(self.t), 0))
        return np.stack([np.asarray(self[nm], dtype=float) for nm in names], axis=1)

    @property
    def frame_indices(self) -> np.ndarray:
        """Indices of ``t_frames`` in ``t`` (the frames are a subset of the time grid)."""
        t, tf = np.asarray(self.t, dtype=float), np.asarray(self.t_frames, dtype=float)
        idx = np.clip(np.searchsorted(t, tf), 0, len(t) - 1)
        near = np.where(np.abs(t[idx - 1] - tf) < np.abs(t[idx] - tf), idx - 1, idx)
        idx = np.where(idx > 0, near, idx)
        if np.any(np.abs(t[idx] - tf) > 1e-9 * max(1.0, float(np.abs(t).max()))):
            raise ValueError("t_frames are not times of t; cannot line the frames up with the signals")
        return idx

    def _missing(self, what: str) -> str | None:
        """Why ``what`` cannot be evaluated from the model (None if it can)."""
        if self.states is None:
            return (
                f"{what} needs the plant states at the frames; this Result has none (a file written "
                "before results kept them)"
            )
        if self.model is None:
            return (
                f"{what} needs the model's field map; pass the model to load_result(path, model=...) "
                "for a loaded result"
            )
        return None

    def _length(self) -> float:
        """The link length L [m] the positions x may span."""
        if self.model is not None:
            return float(self.model.p.L)
        return float(self.field_x[-1]) if len(self.field_x) else 0.0

    def field(self, x, derivative: int = 0) -> np.ndarray:
        r""":math:`\partial_x^d y(x, t)` [m^(1-d)] at the frames, shape (len(t_frames), len(x)).

        From the model's own field map (docs/simulation.md §4) when the result has its states and
        model; otherwise, for ``derivative=0`` only, interpolated on the stored grid ``field_x``.
        """
        x = check_positions("field positions x", x, self._length())
        why = self._missing(f"field(x, derivative={derivative!r})")
        if why is None:
            model, states = self.model, self.states
            assert model is not None and states is not None  # what _missing checked
            return model.field(states.T, x, derivative).T
        if derivative != 0:
            raise ValueError(why)
        return np.array([np.interp(x, self.field_x, row) for row in self.field_y])

    def field_rate(self, x, derivative: int = 0) -> np.ndarray:
        r""":math:`\partial_x^d y_t(x, t)` at the frames, shape (len(t_frames), len(x)), from the model."""
        why = self._missing("field_rate")
        if why is not None:
            raise ValueError(why)
        model, states = self.model, self.states
        assert model is not None and states is not None  # what _missing checked
        return model.field_rate(states.T, np.atleast_1d(np.asarray(x, dtype=float)), derivative).T

    # ------------------------------------------------------------------------------------------
    def metrics(self) -> dict:
        """Response time (2 % band), peak tip deflection, max deformation rate, means, final error.

        ``response_time`` is the first time after which |theta - theta_d| <= 2 % |theta_d|
        holds to the end (inf if never); ``max_deformation_rate`` is the signed y_t(L) of largest
        magnitude [m/s]; means are time averages over the run.
        """
        t, th, thd = self.t, self["theta"], self.theta_d
        rt = settling_time(t, th, thd)
        rate = self["yL_t"]
        i = int(np.argmax(np.abs(rate)))
        T = t[-1] - t[0]
        mean = lambda s: float(np.trapezoid(self[s], t) / T)
        return {
            "response_time": rt,
            "peak_tip_deflection": float(np.abs(self["yL"]).max()),
            "max_deformation_rate": float(rate[i]),
            "mean_tau": mean("tau"),
            "mean_F": mean("F"),
            "final_error": float(th[-1] - thd),
            "overshoot": float(max(0.0, (th.max() - thd) / thd)) if thd > 0 else float("nan"),
        }

    # ------------------------------------------------------------------------------------------
    def plot(self, fig=None, label=None):
        """Paper-style panels: hub angle, hub rate, tip deflection, deformation rate, tau, F."""
        if fig is None:
            fig, _ = plt.subplots(3, 2, figsize=(10, 8), sharex=True, constrained_layout=True)
        axes = fig.axes
        lab = label or self.meta.get("model", {}).get("name", "")
        panels = [
            ("theta", "hub angle θ [rad]"),
            ("theta_t", "hub rate θ_t [rad/s]"),
            ("yL", "tip deflection y(L) [m]"),
            ("yL_t", "deformation rate y_t(L) [m/s]"),
            ("tau", "hub torque τ [N·m]"),
            ("F", "tip force F [N]"),
        ]
        for ax, (nm, yl) in zip(axes, panels, strict=True):
            ax.plot(self.t, self[nm], label=lab, lw=1.2)
            ax.set_ylabel(yl)
            ax.grid(True, alpha=0.3)
        axes[0].axhline(self.theta_d, color="k", ls=":", lw=1, label="θ_d")
        for ax in axes[-2:]:
            ax.set_xlabel("t [s]")
        axes[0].legend(fontsize=8)
        return fig

    # ------------------------------------------------------------------------------------------
    def save(self, path) -> str:
        """Write ``path`` (.npz with the signals, the plant states and JSON metadata), atomically."""
        path = os.fspath(path)
        if not path.endswith(".npz"):
            path += ".npz"
        meta = dict(
            self.meta, theta_d=self.theta_d, signal_names=list(self.signals), state_names=list(self.state_names)
        )
        if self.controller is not None:
            meta["controller_record"] = self.controller.to_dict()
        arrays = {f"sig_{k}": np.asarray(v) for k, v in self.signals.items()}
        if self.states is not None:
            arrays["states"] = self.states
        return atomic_write(
            path,
            lambda fh: write_npz(
                fh,
                dict(
                    t=self.t,
                    t_frames=self.t_frames,
                    field_x=self.field_x,
                    field_y=self.field_y,
                    meta=np.array(json.dumps(to_jsonable(meta))),
                    **arrays,
                ),
            ),
            binary=True,
            suffix=".npz.tmp",
        )


_ARRAYS = ("t", "t_frames", "field_x", "field_y", "meta")

# ``states`` and ``field_y`` are dataclass fields backed by properties, so that either may be a
# callable evaluated on first access (Result's docstring)
# (set after the class, so the dataclass sees plain fields; mypy is told the assignment is meant)
Result.states = property(  # type: ignore[assignment]
    lambda self: self._resolve("states"), lambda self, v: self._defer("states", v)
)
Result.field_y = property(  # type: ignore[assignment]
    lambda self: self._resolve("field_y"), lambda self, v: self._defer("field_y", v)
)


def load_result(path, model=None) -> Result:
    """Read a result written by :meth:`Result.save`.

    Parameters
    ----------
    path : str or path-like
    model : SecondOrderSystem or FirstOrderSystem, optional
        The run's model, to give the loaded result its field map back (:meth:`Result.field` with
        derivatives, :meth:`Result.field_rate`). It must carry the run's name, parameters and
        number of states (ValueError otherwise).

    Files written before results kept the plant states and the controller record still load:
    ``states`` is then None and ``controller`` is read from ``meta["controller"]`` (law None).

    Raises
    ------
    FileNotFoundError
        If ``path`` does not exist.
    ValueError
        Naming the file and what is wrong, for anything that is not a whole flexmodal result:
        empty, truncated or corrupt archives, random bytes, pickled objects, missing keys,
        unreadable metadata, signals of the wrong length.
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"no result file {path!r}")
    bad = lambda what: ValueError(f"{path!r} is not a flexmodal result file: {what}")
    if os.path.getsize(path) == 0:
        raise bad("the file is empty")
    if not zipfile.is_zipfile(path):
        raise bad("not an .npz archive (truncated or not written by Result.save)")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in _ARRAYS if k not in z.files]
            if missing:
                raise bad(f"missing arrays {missing}")
            meta = json.loads(str(z["meta"]))
            if not isinstance(meta, dict) or "signal_names" not in meta or "theta_d" not in meta:
                raise bad("metadata lacks signal_names or theta_d")
            names = meta.pop("signal_names")
            theta_d = float(meta.pop("theta_d"))
            state_names = tuple(meta.pop("state_names", ()))
            record = meta.pop("controller_record", None)
            lost = [k for k in names if f"sig_{k}" not in z.files]
            if lost:
                raise bad(f"signals {lost} are listed but not stored")
            signals = {k: z[f"sig_{k}"] for k in names}
            states = z["states"] if "states" in z.files else None
            arrays = {k: z[k] for k in _ARRAYS[:4]}
    except ValueError as exc:
        if str(exc).startswith(repr(path)):
            raise
        if "allow_pickle" in str(exc):
            raise bad("it holds pickled Python objects, which Result.save never writes (not loaded)") from None
        raise bad(f"unreadable content ({type(exc).__name__}: {str(exc)[:120]})") from None
    except (OSError, EOFError, KeyError, TypeError, zipfile.BadZipFile, zlib.error, json.JSONDecodeError) as exc:
        raise bad(f"corrupt archive ({type(exc).__name__}: {str(exc)[:120]})") from None
    n = len(arrays["t"])
    short = [k for k, v in signals.items() if np.shape(v) != (n,)]
    if short:
        raise bad(f"signals {short[:3]} do not match the {n} time points")
    fo = None if model is None else _check_model(model.first_order(), meta, states)
    return Result(
        arrays["t"],
        signals,
        theta_d,
        meta,
        arrays["t_frames"],
        arrays["field_x"],
        arrays["field_y"],
        states,
        state_names,
        fo,
        None if record is None else ControllerRecord.from_dict(record),
    )


def _check_model(fo, meta: dict, states):
    """``fo`` if it is the model of the run described by ``meta``; ValueError naming what differs."""
    run = meta.get("model", {})
    if fo.name != run.get("name") or fo.n_states != run.get("n_states"):
        raise ValueError(
            f"model {fo.name!r} ({fo.n_states} states) is not the run's model "
            f"{run.get('name')!r} ({run.get('n_states')} states)"
        )
    params = meta.get("parameters")
    if isinstance(params, dict):  # files written before the damping fields existed: undamped
        params = {**dict.fromkeys(DAMPING, 0.0), **params}
    if fo.p.to_dict() != params:
        raise ValueError(
            f"model {fo.name!r} has other parameters than the run: {fo.p.to_dict()} != {meta.get('parameters')}"
        )
    if states is None:
        raise ValueError(
            "the file has no plant states (written before results kept them): a model gives it no field derivatives"
        )
    return fo
