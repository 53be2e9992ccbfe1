r"""Open-loop eigenstructure of any model: frequency tables, poles and zeros, Bode and eigenvalue plots.

Every function takes models of any kind (full, assumed-mode, Galerkin, balanced) through their
common interface (``natural_frequencies``, ``statespace``, ``first_order``), so the same analysis
runs on all of them (docs/reductions.md §4).

Transmission zeros of a single-input single-output channel :math:`(A, b, c, d)` are the finite
generalized eigenvalues of the Rosenbrock pencil (docs eq. (R11))

.. math::

    \begin{pmatrix} A & b \\ c & d \end{pmatrix} z = s \begin{pmatrix} I & 0 \\ 0 & 0\end{pmatrix} z,

computed with the QZ algorithm. For models with hundreds of states this is more reliable than
SLICOT's AB08ND (which python-control's ``zeros`` uses when slycot is present): on ``fem:40``,
``tau -> lL``, AB08ND's third zero pair comes out as 600 ± 120j while QZ gives the real pair ±564
that ``fd:100`` and the refined meshes agree on. Polynomial routes (``ss2tf``) are hopeless beyond
a few modes.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MultipleLocator
from scipy.optimize import brentq

from flexmodal.deferred import deferred
from flexmodal.lti import check_omega, sort_complex, transmission_zeros
from flexmodal.lti import frequency_response as lti_frequency_response
from flexmodal.params import (
    Manipulator,
    check_analysable,
    check_bool,
    check_choice,
    check_count,
    check_manipulator,
    check_model,
    check_names,
    check_positive,
)
from flexmodal.pde.exact import exact_frequencies
from flexmodal.pde.transcendental import pde_model
from flexmodal.specs import build_model
from flexmodal.system import INPUTS, SecondOrderSystem

control = deferred("control")  # python-control: imported on first use (flexmodal.deferred)

__all__ = [
    "ConvergenceStudy",
    "FrequencyTable",
    "bode_compare",
    "convergence_plot",
    "convergence_study",
    "eigen_plot",
    "exact_tip_zeros",
    "frequency_response",
    "frequency_table",
    "model_size",
    "poles_zeros",
    "transmission_zeros",
]


# --- helpers ------------------------------------------------------------------------------------------
def _named(models, p: Manipulator | None = None) -> dict:
    """Mapping name -> model from a model, a sequence of models/spec strings, or a mapping."""
    if isinstance(models, Mapping):
        items = list(models.items())
    else:
        seq = [models] if not isinstance(models, Sequence) or isinstance(models, str) else list(models)
        built = [
            build_model(m, p) if isinstance(m, str) else check_analysable(m, f"models[{i}]") for i, m in enumerate(seq)
        ]
        items = [(m.name, m) for m in built]
        names = [nm for nm, _ in items]
        dup = sorted({nm for nm in names if names.count(nm) > 1})
        if dup:
            raise ValueError(f"several models are named {dup}; pass a mapping name -> model")
    if not items:
        raise ValueError("no models given")
    for nm, m in items:
        if isinstance(m, str):
            raise ValueError(f"model {nm!r} is a spec string; pass the parameters p= to build it")
        check_analysable(m, f"models[{nm!r}]")
    return dict(items)


def model_size(model) -> int:
    """Number of elastic degrees of freedom (n_dof - 1), or elastic states / 2 for a first-order model."""
    check_model(model)
    if isinstance(model, SecondOrderSystem):
        return model.n_dof - 1
    return (model.first_order().n_states - 2) // 2


def _frequencies(model, n: int) -> np.ndarray:
    """First n nonzero frequencies of a model, padded with NaN where it has fewer."""
    k = min(n, model.n_dof - 1) if isinstance(model, SecondOrderSystem) else n
    w = np.asarray(model.natural_frequencies(k), dtype=float) if k >= 1 else np.zeros(0)
    return np.concatenate([w, np.full(n - w.size, np.nan)])


# --- frequency table ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class FrequencyTable:
    """Natural frequencies of several models against the exact ones (rad/s).

    Attributes
    ----------
    exact : numpy.ndarray
        (n,) exact frequencies (hub free) from the characteristic equation.
    omega : dict str -> numpy.ndarray
        (n,) frequencies of each model, NaN where a model has fewer modes.
    p : Manipulator
    """

    exact: np.ndarray
    omega: dict
    p: Manipulator
    descriptions: dict = field(default_factory=dict)

    @property
    def rel_error(self) -> dict:
        """(omega - exact) / exact for every model."""
        return {nm: (w - self.exact) / self.exact for nm, w in self.omega.items()}

    def to_dict(self) -> dict:
        nan = lambda a: [None if not np.isfinite(v) else float(v) for v in a]
        return {
            "parameters": self.p.to_dict(),
            "unit": "rad/s",
            "exact": self.exact.tolist(),
            "models": {
                nm: {
                    "omega": nan(w),
                    "rel_error": nan(self.rel_error[nm]),
                    "description": self.descriptions.get(nm, ""),
                }
                for nm, w in self.omega.items()
            },
        }

    def to_json(self, **kw) -> str:
        return json.dumps(self.to_dict(), indent=kw.pop("indent", 2), **kw)

    def to_markdown(self) -> str:
        names = list(self.omega)
        head = "| mode | exact [rad/s] | " + " | ".join(f"{nm} [rad/s] | rel. err" for nm in names) + " |"
        sep = "|---" * (2 + 2 * len(names)) + "|"
        rows = [head, sep]
        for k, e in enumerate(self.exact):
            cells = [f"{k + 1}", f"{e:.6f}"]
            for nm in names:
                w, r = self.omega[nm][k], self.rel_error[nm][k]
                cells += ["–", "–"] if not np.isfinite(w) else [f"{w:.6f}", f"{r:.2e}"]
            rows.append("| " + " | ".join(cells) + " |")
        return "\n".join(rows)

    def __str__(self) -> str:
        names = list(self.omega)
        lines = [f"{'mode':>4} {'exact':>14}" + "".join(f" {nm:>22} {'rel.err':>9}" for nm in names)]
        for k, e in enumerate(self.exact):
            row = f"{k + 1:>4} {e:>14.6f}"
            for nm in names:
                w, r = self.omega[nm][k], self.rel_error[nm][k]
                row += f" {'-':>22} {'-':>9}" if not np.isfinite(w) else f" {w:>22.6f} {r:>9.1e}"
            lines.append(row)
        return "\n".join(lines)


def frequency_table(models, n: int = 6, p: Manipulator | None = None) -> FrequencyTable:
    """Tabulate each model's first ``n`` nonzero frequencies against the exact ones.

    Parameters
    ----------
    models : model, sequence of models or spec strings, or mapping name -> model
        All built from the same :class:`Manipulator`.
    n : int
        Number of frequencies, >= 1.
    p : Manipulator, optional
        Needed only to build spec strings (``"fem:40"``); defaults to the models' parameters.

    Returns
    -------
    FrequencyTable
        ``str()`` is a text table, ``to_dict()`` / ``to_json()`` / ``to_markdown()`` for files.
    """
    n = check_count("n", n, 1)
    named = _named(models, p)
    ps = {m.p for m in named.values()}
    if len(ps) != 1:
        raise ValueError("frequency_table compares models of one Manipulator; got several parameter sets")
    (pm,) = ps
    return FrequencyTable(
        exact_frequencies(pm, n),
        {nm: _frequencies(m, n) for nm, m in named.items()},
        pm,
        {nm: getattr(m, "description", "") for nm, m in named.items()},
    )


# --- poles and zeros -----------------------------------------------------------------------------------
def _tip_zero_char(y: float) -> float:
    """Sin y + cos y tanh y: zero exactly where tan y = -tanh y (bounded for every y)."""
    return float(np.sin(y) + np.cos(y) * np.tanh(y))


def exact_tip_zeros(p: Manipulator, n: int) -> np.ndarray:
    r"""The first ``n`` positive transmission zeros of hub torque -> tip displacement of the PDE [1/s].

    On the zero dynamics :math:`l(L,t) \equiv 0`; with :math:`F = 0` the payload's balance then
    gives :math:`l_{xxx}(L) = 0`, the hub equation only defines :math:`\tau`, so
    :math:`l = W(x)e^{st}` solves :math:`EI\,W'''' = -\rho s^2 W`, :math:`W(0) = W(L) = W''(L) =
    W'''(L) = 0` (docs eq. (R12)). For real s, :math:`\beta L = \lambda e^{i\pi/4}` and the
    solutions are :math:`e^{\pm a x}\cos ax`, :math:`e^{\pm a x}\sin ax` with
    :math:`aL = y = \lambda/\sqrt2`; the four conditions reduce to the closed form

    .. math::

        \tan y = -\tanh y, \qquad s = \pm 2y^2\sqrt{EI/(\rho L^4)},

    solved as :math:`\sin y + \cos y\tanh y = 0` (bounded: no cosh/sinh cancellation), one root
    in each :math:`((k - \tfrac12)\pi, k\pi)`. The zeros are real pairs :math:`\pm s_k`
    (non-minimum phase) and depend on neither :math:`I_m` nor :math:`m`. Table 1: 42.2815,
    228.486, 564.217, 1049.16 1/s. (An unscaled 3×3 cosh/sinh determinant, used before, lost every
    digit past λ ≈ 25, from the 6th zero on.)
    """
    check_manipulator(p)
    n = check_count("n", n, 1)
    y = np.array(
        [
            brentq(_tip_zero_char, (k - 0.5) * np.pi, k * np.pi, xtol=1e-15, rtol=4 * np.finfo(float).eps)
            for k in range(1, n + 1)
        ]
    )
    return 2.0 * p.omega0 * y**2


def poles_zeros(model, input: str = "tau", output: str = "theta", method: str = "pencil"):
    """Open-loop poles and transmission zeros of one input-output channel.

    Parameters
    ----------
    model : any flexmodal model
    input : str
        One of ``tau, F, p1, p2``.
    output : str
        A measurement name.
    method : {"pencil", "control"}
        ``"pencil"``: QZ on the Rosenbrock pencil (:func:`transmission_zeros`, default);
        ``"control"``: ``control.zeros`` (SLICOT AB08ND when slycot is installed).

    Returns
    -------
    poles, zeros : numpy.ndarray
        Complex, sorted by modulus [rad/s]. Poles via ``control.poles`` of the model's
        ``statespace``.
    """
    check_analysable(model)
    method = check_choice("zeros method", method, ("pencil", "control"))
    if hasattr(model, "poles_zeros"):  # a model that answers itself (the PDE: transcendental)
        return model.poles_zeros(input, output)
    check_names("input", input, INPUTS, "input")
    sys = model.statespace(inputs=[input], outputs=[output])
    poles = sort_complex(control.poles(sys))
    if method == "pencil":
        zeros = transmission_zeros(sys.A, sys.B, sys.C, sys.D)
    else:
        zeros = sort_complex(control.zeros(sys))
    return poles, zeros


def frequency_response(model, omega, inputs=None, outputs=None, sigma: float = 0.0) -> np.ndarray:
    """H(sigma + j omega) of any model: complex (n_outputs, n_inputs, len(omega)).

    A model with its own ``frequency_response`` (the PDE model, exact) answers itself; every
    state-space model, and a tuple ``(A, B, C, D)``, goes through
    :func:`flexmodal.lti.frequency_response`.
    """
    if isinstance(model, tuple):
        return lti_frequency_response(model, omega, sigma=sigma)
    check_analysable(model)
    if hasattr(model, "frequency_response"):
        return model.frequency_response(omega, inputs, outputs, sigma=sigma)
    return lti_frequency_response(model, omega, inputs, outputs, sigma=sigma)


def _phase_deg(h: np.ndarray) -> np.ndarray:
    """Unwrapped phase in degrees, shifted by a multiple of 360 so that it starts in (-270, 90]."""
    ph = np.degrees(np.unwrap(np.angle(h)))
    return ph - 360.0 * np.ceil((ph[0] - 90.0) / 360.0)


def _default_omega(p: Manipulator, n_points: int = 3000) -> np.ndarray:
    w = exact_frequencies(p, 6)
    return np.logspace(np.log10(0.1 * w[0]), np.log10(1.5 * w[-1]), n_points)


def bode_compare(
    models, input: str = "tau", output: str = "theta", omega=None, p: Manipulator | None = None, reference: bool = True
):
    r"""Bode magnitude and phase of one channel for several models, overlaid.

    The response is evaluated at :math:`s = \sigma + j\omega` with :math:`\sigma = 10^{-3}\omega_{min}`
    (the limit of light damping), so that the phase of undamped models jumps by -180° at each
    pole and +180° at each zero, as it does for any lightly damped model; the magnitude is
    unaffected except exactly at the (otherwise infinite) resonance peaks.

    Parameters
    ----------
    models : model, sequence of models/specs, or mapping name -> model
    input, output : str
        The channel.
    omega : array_like, optional
        Frequencies [rad/s]; default 0.1 omega_1 ... 1.5 omega_6, log-spaced.
    reference : bool
        Overlay the PDE's exact response (docs/model.md §6), black dashed, unless a model named
        ``pde`` is among ``models``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    named = _named(models, p)
    pm = next(iter(named.values())).p
    check_names("input", input, INPUTS, "input")
    for m in named.values():
        if output not in m.output_names:  # KeyError, as FirstOrderSystem.index
            raise KeyError(f"model {m.name!r} has no measurement {output!r}; it has {tuple(m.output_names)}")
    omega = _default_omega(pm) if omega is None else check_omega(omega)
    if np.any(omega <= 0):
        raise ValueError("omega must be > 0 [rad/s] (a logarithmic axis)")
    reference = check_bool("reference", reference)
    fig = Figure(figsize=(8, 6.5), layout="constrained")
    ax_m, ax_p = fig.subplots(2, 1, sharex=True)
    for k, (nm, m) in enumerate(named.items()):
        st = _style(k)
        h = frequency_response(m, omega, [input], [output], sigma=1e-3 * omega.min())[0, 0]
        ax_m.loglog(omega, np.abs(h), label=nm, color=st["color"], lw=st["lw"])
        ax_p.semilogx(omega, _phase_deg(h), color=st["color"], lw=st["lw"])
    if reference and "pde" not in named:
        h = pde_model(pm).frequency_response(omega, [input], [output], sigma=1e-3 * omega.min())[0, 0]
        ax_m.loglog(omega, np.abs(h), "k--", lw=1.0, label="pde (exact, reference)")
        ax_p.semilogx(omega, _phase_deg(h), "k--", lw=1.0)
    for w in exact_frequencies(pm, 6):
        ax_m.axvline(w, color="0.85", lw=0.8, zorder=0)
    ax_m.set_ylabel(f"|{output} / {input}|  [SI]")
    ax_p.set_ylabel("phase [deg]")
    ax_p.yaxis.set_major_locator(MultipleLocator(180))
    ax_p.set_xlabel("frequency ω [rad/s]  (grey lines: exact natural frequencies)")
    ax_m.set_title(f"open-loop frequency response {input} → {output}")
    ax_m.legend(fontsize=8)
    for ax in (ax_m, ax_p):
        ax.grid(True, which="both", alpha=0.3)
    return fig


def _style(k: int) -> dict:
    """Colour, marker and line width of the k-th model (wide lines first, so overlaps stay visible)."""
    markers = ["o", "s", "^", "D", "v", "p", "h", "*"]
    widths = [3.2, 2.4, 1.8, 1.3, 1.0, 1.0, 1.0, 1.0]
    return {"color": f"C{k % 10}", "marker": markers[k % 8], "lw": widths[k % 8]}


# --- eigenvalue plot ------------------------------------------------------------------------------------
def eigen_plot(
    models, n_error: int = 10, p: Manipulator | None = None, max_freq: float | None = None, reference: bool = True
):
    """Open-loop eigenvalues of several models and their frequency errors vs mode index.

    Three panels: (a) eigenvalues with Im > 0 in the complex plane (Re on a symmetric-log axis, so
    undamped models sit on Re = 0 and the balanced model's added damping shows; Im on a log axis;
    the rigid double eigenvalue at 0 cannot be drawn on it); (b) the same imaginary parts as a
    ladder, one column per model, against the exact frequencies (grey lines); (c) relative error of
    the first ``n_error`` natural frequencies against the exact ones.

    Parameters
    ----------
    models : model, sequence of models/specs, or mapping name -> model
    n_error : int
        Modes in panel (c) and exact lines in (b).
    max_freq : float, optional
        Draw eigenvalues only up to this |Im| [rad/s] (default: all).
    reference : bool
        Mark the PDE's exact eigenvalues ±iω_k in (a) (black +; up to ``max_freq``, default the
        first 40) unless a model named ``pde`` is among ``models``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    named = _named(models, p)
    pm = next(iter(named.values())).p
    n_error = check_count("n_error", n_error, 1)
    max_freq = None if max_freq is None else check_positive("max_freq", max_freq)
    reference = check_bool("reference", reference)
    exact = exact_frequencies(pm, n_error)
    fig = Figure(figsize=(15, 5.8), layout="constrained")
    ax_e, ax_l, ax_r = fig.subplots(1, 3, width_ratios=[1.0, 0.8, 1.0])
    sizes = np.linspace(90, 25, max(len(named), 2))
    idx = np.arange(1, n_error + 1)
    for k, (nm, m) in enumerate(named.items()):
        st = _style(k)
        lam = m.poles()
        lam = lam[lam.imag > 1e-9]
        if max_freq is not None:
            lam = lam[lam.imag <= max_freq]
        kw = dict(s=sizes[k], facecolors="none", edgecolors=st["color"], marker=st["marker"], lw=1.2)
        ax_e.scatter(lam.real, lam.imag, label=f"{nm} ({lam.size})", **kw)
        ax_l.scatter(np.full(lam.size, k), lam.imag, marker="_", s=400, color=st["color"], lw=1.5)
        err = np.abs(_frequencies(m, n_error) - exact) / exact
        ok = np.isfinite(err)
        ax_r.semilogy(idx[ok], np.maximum(err[ok], 1e-16), marker=st["marker"], color=st["color"], label=nm)
    if reference and "pde" not in named:
        ref = pde_model(pm).poles(
            40 if max_freq is None else 2 + 2 * int(np.sum(exact_frequencies(pm, 60) <= max_freq))
        )
        ref = ref[ref.imag > 1e-9]
        kw = dict(s=60, marker="+", color="k", lw=1.0, zorder=5)
        ax_e.scatter(ref.real, ref.imag, label=f"pde (exact, reference; {ref.size})", **kw)
    for w in exact:
        ax_l.axhline(w, color="0.75", lw=0.7, zorder=0)
    ax_e.set_xscale("symlog", linthresh=1e-2)
    ax_e.set_yscale("log")
    ax_e.set_xlabel("Re λ [1/s]  (symlog; undamped models at 0)")
    ax_e.set_ylabel("Im λ [rad/s]  (log; rigid double eigenvalue at 0 not shown)")
    ax_e.set_title("(a) open-loop eigenvalues, Im λ > 0")
    ax_e.legend(fontsize=8, title="model (eigenvalues shown)", title_fontsize=8)
    ax_l.set_yscale("log")
    ax_l.set_xticks(range(len(named)), list(named), rotation=30, ha="right", fontsize=8)
    ax_l.set_xlim(-0.6, len(named) - 0.4)
    ax_l.set_ylabel("Im λ [rad/s]")
    ax_l.set_title(f"(b) eigenvalue ladder (grey: exact ω1..ω{n_error})")
    ax_r.set_xlabel("mode index k")
    ax_r.set_ylabel("|ω_k − ω_k,exact| / ω_k,exact  (floor 1e-16)")
    ax_r.set_title("(c) natural-frequency error vs the characteristic equation")
    ax_r.set_xticks(idx)
    ax_r.legend(fontsize=8)
    for ax in (ax_e, ax_l, ax_r):
        ax.grid(True, which="both", alpha=0.3)
    return fig


# --- convergence ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ConvergenceStudy:
    """Frequencies of model families against their size.

    Attributes
    ----------
    exact : numpy.ndarray
        (n,) exact frequencies [rad/s].
    families : dict str -> dict
        For each family (a spec template such as ``"amm:{n}/polynomial"``): ``sizes`` (elastic
        dofs), ``specs`` and ``omega`` (len(sizes), n) with NaN where a model has fewer modes.
    """

    exact: np.ndarray
    families: dict

    def rel_error(self, family: str) -> np.ndarray:
        return (self.families[family]["omega"] - self.exact) / self.exact

    def to_dict(self) -> dict:
        out = {"exact": self.exact.tolist(), "families": {}}
        for fam, d in self.families.items():
            err = self.rel_error(fam)
            out["families"][fam] = {
                "specs": d["specs"],
                "sizes": d["sizes"],
                "rel_error": [[None if not np.isfinite(v) else float(v) for v in row] for row in err],
            }
        return out

    def to_markdown(self, mode_labels: bool = True) -> str:
        n = self.exact.size
        head = "| model | size | " + " | ".join(f"ω{k + 1} rel. err" for k in range(n)) + " |"
        rows = [head, "|---" * (2 + n) + "|"]
        for fam, d in self.families.items():
            for spec, size, err in zip(d["specs"], d["sizes"], self.rel_error(fam), strict=True):
                cells = ["–" if not np.isfinite(e) else f"{e:.2e}" for e in err]
                rows.append(f"| {spec} | {size} | " + " | ".join(cells) + " |")
        return "\n".join(rows)


def convergence_study(p: Manipulator, families: Mapping[str, Sequence], n: int = 3) -> ConvergenceStudy:
    """Relative errors of the first ``n`` frequencies of model families against their size.

    Parameters
    ----------
    p : Manipulator
    families : mapping label -> sizes or models
        E.g. ``{"amm:{n}/clamped-free": [1, 2, 4, 8], "fem:{n}": [1, 2, 4]}``: integer sizes are
        formatted into the label and built with :func:`flexmodal.specs.build_model`; the entries
        may also be models built by the caller (for reductions a spec string cannot name).
    n : int
        Number of frequencies.
    """
    p, n = check_manipulator(p), check_count("n", n, 1)
    if not isinstance(families, Mapping):
        raise TypeError(f"families must be a mapping label -> sizes or models, got {type(families).__name__}")
    if not families:
        raise ValueError("families is empty: give at least one family label -> sizes")
    exact = exact_frequencies(p, n)
    fams = {}
    for label, entries in families.items():
        models = [build_model(label.format(n=e), p) if isinstance(e, (int, np.integer)) else e for e in entries]
        fams[label] = {
            "specs": [m.name for m in models],
            "sizes": [model_size(m) for m in models],
            "omega": np.array([_frequencies(m, n) for m in models]),
        }
    return ConvergenceStudy(exact, fams)


def convergence_plot(study: ConvergenceStudy):
    """One panel per frequency: relative error against model size (elastic dofs), log-log."""
    n = study.exact.size
    fig = Figure(figsize=(4.2 * n, 4.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, n, sharey=True))
    for k, ax in enumerate(axes):
        for j, fam in enumerate(study.families):
            st = _style(j)
            sizes = np.asarray(study.families[fam]["sizes"], dtype=float)
            err = np.abs(study.rel_error(fam)[:, k])
            ok = np.isfinite(err)
            ax.loglog(
                sizes[ok],
                np.maximum(err[ok], 1e-16),
                marker=st["marker"],
                color=st["color"],
                label=fam.replace(":{n}", ""),
            )
        ax.set_title(f"mode {k + 1}: ω = {study.exact[k]:.3f} rad/s")
        ax.set_xlabel("elastic degrees of freedom")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("|relative frequency error|  (floor 1e-16)")
    axes[-1].legend(fontsize=8)
    return fig
