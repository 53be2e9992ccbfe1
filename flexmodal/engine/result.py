"""Simulation results: named signals, controller states, field y(x, t), metrics, plots, files
(docs/simulation.md §4)."""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from dataclasses import dataclass, field

import numpy as np

from flexmodal.io import atomic_write, to_jsonable
from flexmodal.params import check_positions
import matplotlib.pyplot as plt

__all__ = ["Result", "load_result", "SETTLING_BAND"]

#: The response time is the first time after which |theta - theta_d| stays within this fraction of
#: |theta_d| (the 2 % band).
SETTLING_BAND = 0.02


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
    """

    t: np.ndarray
    signals: dict
    theta_d: float
    meta: dict
    t_frames: np.ndarray
    field_x: np.ndarray
    field_y: np.ndarray
    _model_field: object = field(default=None, repr=False)
    _frames: np.ndarray | None = field(default=None, repr=False)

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

    def field(self, x) -> np.ndarray:
        """Deflection y(x, t) [m], shape (len(t_frames), len(x))."""
        x = check_positions("field positions x", x, float(self.field_x[-1]) if len(self.field_x) else 0.0)
        if self._model_field is not None and self._frames is not None:
            return (self._model_field(self._frames.T, x)).T
        return np.array([np.interp(x, self.field_x, row) for row in self.field_y])

    # ------------------------------------------------------------------------------------------
    def metrics(self) -> dict:
        """Response time (2 % band), peak tip deflection, max deformation rate, means, final error.

        ``response_time`` is the first time after which |theta - theta_d| <= 2 % |theta_d|
        holds to the end (inf if never); ``max_deformation_rate`` is the signed y_t(L) of largest
        magnitude [m/s]; means are time averages over the run.
        """
        t, th, thd = self.t, self["theta"], self.theta_d
        band = SETTLING_BAND * abs(thd) if thd != 0 else SETTLING_BAND
        out = np.abs(th - thd) > band
        if out[-1]:
            rt = float("inf")
        elif not out.any():
            rt = 0.0
        else:
            rt = float(t[np.flatnonzero(out)[-1] + 1])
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
        panels = [("theta", "hub angle θ [rad]"), ("theta_t", "hub rate θ_t [rad/s]"),
                  ("yL", "tip deflection y(L) [m]"), ("yL_t", "deformation rate y_t(L) [m/s]"),
                  ("tau", "hub torque τ [N·m]"), ("F", "tip force F [N]")]
        for ax, (nm, yl) in zip(axes, panels):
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
        """Write ``path`` (.npz with the signals and JSON metadata), atomically."""
        path = os.fspath(path)
        if not path.endswith(".npz"):
            path += ".npz"
        meta = dict(self.meta, theta_d=self.theta_d, signal_names=list(self.signals))
        arrays = {f"sig_{k}": np.asarray(v) for k, v in self.signals.items()}
        return atomic_write(path, lambda fh: np.savez_compressed(
            fh, t=self.t, t_frames=self.t_frames, field_x=self.field_x, field_y=self.field_y,
            meta=np.array(json.dumps(to_jsonable(meta))), **arrays), binary=True, suffix=".npz.tmp")


_ARRAYS = ("t", "t_frames", "field_x", "field_y", "meta")


def load_result(path) -> Result:
    """Read a result written by :meth:`Result.save`.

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
            lost = [k for k in names if f"sig_{k}" not in z.files]
            if lost:
                raise bad(f"signals {lost} are listed but not stored")
            signals = {k: z[f"sig_{k}"] for k in names}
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
    return Result(arrays["t"], signals, theta_d, meta, arrays["t_frames"], arrays["field_x"], arrays["field_y"])
