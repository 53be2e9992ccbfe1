"""How a law is implemented: sampling, hold, delay, actuator limits, sensor quantization and noise,
and how rates are obtained (docs/simulation.md §7).

``Loop()`` is the ideal loop (continuous, instantaneous, exact rates): ``simulate(..., loop=Loop())``
is the run without a loop, bit for bit. Any other field makes :func:`flexmodal.simulate` run the
sampled-data loop of :mod:`flexmodal.engine.sampled`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from flexmodal.params import check_finite

__all__ = ["INPUT_NAMES", "MEASURED", "RATES", "Loop"]

#: The law outputs an actuator field (saturation, rate_limit, dead_zone) may name.
INPUT_NAMES = ("tau", "F")
#: The measurements a sensor field (quantization, noise) may name.
MEASURED = ("theta", "yL", "lL", "lxxx_L", "lxx_0", "theta_t", "yL_t", "lL_t", "lxxx_L_t")
#: The rates ``rate_estimate="difference"`` derives from their sampled base signal.
RATES = {"theta_t": "theta", "yL_t": "yL", "lL_t": "lL", "lxxx_L_t": "lxxx_L"}
_HOLDS = ("zoh", "foh")


def _per_name(field_name: str, value, names, positive: bool = True) -> dict:
    """A number (every name) or a mapping name -> number, checked: {} for None."""
    if value is None:
        return {}
    if isinstance(value, dict):
        items = dict(value)
    else:
        items = dict.fromkeys(names, value)
    out = {}
    for nm, v in items.items():
        if nm not in names:
            raise ValueError(f"Loop {field_name}: unknown signal {nm!r}; it applies to {', '.join(names)}")
        v = check_finite(f"Loop {field_name}[{nm!r}]", v)
        if positive and not v > 0:
            raise ValueError(f"Loop {field_name}[{nm!r}] = {v:g} must be > 0")
        if not positive and v < 0:
            raise ValueError(f"Loop {field_name}[{nm!r}] = {v:g} must be >= 0")
        out[nm] = float(v)
    return out


def _noise(value) -> dict:
    """{signal: (std, bandwidth or None)} from {signal: std} or {signal: (std, bandwidth [rad/s])}."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ValueError(
            "Loop noise must be a mapping {signal: std} or {signal: (std, bandwidth)}, e.g. {'theta': 1e-4}"
        )
    out = {}
    for nm, v in value.items():
        if nm not in MEASURED:
            raise ValueError(f"Loop noise: unknown signal {nm!r}; it applies to {', '.join(MEASURED)}")
        std, bw = (v, None) if not isinstance(v, (tuple, list)) else (tuple(v) + (None,))[:2]
        std = check_finite(f"Loop noise[{nm!r}] std", std)
        if not std > 0:
            raise ValueError(f"Loop noise[{nm!r}] std = {std:g} must be > 0")
        if bw is not None:
            bw = check_finite(f"Loop noise[{nm!r}] bandwidth", bw)
            if not bw > 0:
                raise ValueError(f"Loop noise[{nm!r}] bandwidth = {bw:g} rad/s must be > 0")
        out[nm] = (float(std), None if bw is None else float(bw))
    return out


def _rate_estimate(value):
    """("exact", 0.0) or ("difference", time constant >= 0) from "exact", "difference",
    "difference:TAU" or ("difference", TAU).
    """
    if value == "exact":
        return ("exact", 0.0)
    if isinstance(value, str) and value.startswith("difference"):
        rest = value[len("difference") :]
        if rest == "":
            return ("difference", 0.0)
        if rest.startswith(":"):
            try:
                tau = float(rest[1:])
            except ValueError:
                raise ValueError(f"Loop rate_estimate {value!r}: the time constant after ':' is not a number") from None
            value = ("difference", tau)
        else:
            raise ValueError(f"Loop rate_estimate {value!r}: use 'exact', 'difference' or 'difference:TAU'")
    if isinstance(value, tuple) and len(value) == 2 and value[0] == "difference":
        tau = check_finite("Loop rate_estimate time constant", value[1])
        if tau < 0:
            raise ValueError(f"Loop rate_estimate time constant = {tau:g} s must be >= 0")
        return ("difference", float(tau))
    raise ValueError(f"Loop rate_estimate {value!r}: use 'exact', 'difference' or 'difference:TAU' (TAU [s] >= 0)")


@dataclass(frozen=True)
class Loop:
    r"""The implementation of a law (docs/simulation.md §7).

    Parameters
    ----------
    sample_time : float, optional
        T [s] > 0: the law is evaluated at t = kT and its output held. None: the law is
        continuous; a loop with other non-ideal fields then runs sampled at the output step dt
        (stated in ``result.meta["loop"]``).
    delay : float
        h [s] >= 0: the law's outputs reach τ and F h seconds after the sample that computed them
        (the loop delay of ``pde_model(p).closed_loop_poles(law, delay=h)``); any h, not only a
        multiple of T.
    hold : {"zoh", "foh"}
        Zero-order hold, or the causal first-order hold :math:`u(t) = u_k + (t - t_k)(u_k - u_{k-1})/T`
        (as ``analysis.sampled_poles``).
    saturation, rate_limit, dead_zone : float or dict, optional
        Actuator limits per input ("tau" [N·m], "F" [N]; a number applies to both): the command
        passes the dead zone :math:`u - \mathrm{sign}(u)\min(|u|, d)`, then the rate limit
        (a change of at most r·T per sample), then the saturation :math:`\mathrm{clip}(u, -s, s)`.
    quantization : dict, optional
        Sensor resolution per measurement, e.g. ``{"theta": 2*pi/20000}`` (an encoder of 20 000
        counts per revolution): the law reads :math:`q\,\mathrm{round}(y/q)`.
    noise : dict, optional
        Sensor noise per measurement: ``{name: std}`` (white: independent at each sample) or
        ``{name: (std, bandwidth)}`` (first-order band-limited, bandwidth [rad/s], stationary
        standard deviation std), added before the quantization.
    seed : int, optional
        Seed of the noise (``numpy.random.default_rng``); required with noise in a sweep.
    rate_estimate : str
        How the law gets θ_t, y_t(L), l_t(L) and l_xxxt(L): ``"exact"`` (the model's rate rows; a
        force-balance tip shear has no exact sampled rate) or ``"difference"`` /
        ``"difference:TAU"``: the backward difference of the sampled base signal, filtered by a
        first-order lag of time constant TAU [s] (:math:`r_k = (\mathrm{TAU}\,r_{k-1} + b_k -
        b_{k-1})/(\mathrm{TAU} + T)`, 0 at the first sample).
    """

    sample_time: float | None = None
    delay: float = 0.0
    hold: str = "zoh"
    saturation: float | dict | None = None
    rate_limit: float | dict | None = None
    dead_zone: float | dict | None = None
    quantization: dict | None = None
    noise: dict | None = None
    seed: int | None = None
    rate_estimate: str | tuple = "exact"
    # checked and normalised forms (not arguments)
    limits: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.sample_time is not None:
            T = check_finite("Loop sample_time", self.sample_time)
            if not T > 0:
                raise ValueError(f"Loop sample_time = {T:g} s must be > 0 (or None: a continuous law)")
            object.__setattr__(self, "sample_time", float(T))
        h = check_finite("Loop delay", self.delay)
        if h < 0:
            raise ValueError(f"Loop delay = {h:g} s must be >= 0")
        object.__setattr__(self, "delay", float(h))
        if self.hold not in _HOLDS:
            raise ValueError(f"Loop hold {self.hold!r}: use one of {', '.join(_HOLDS)}")
        if self.seed is not None and (isinstance(self.seed, bool) or not isinstance(self.seed, int)):
            raise ValueError(f"Loop seed must be an integer, got {self.seed!r}")
        if self.quantization is not None and not isinstance(self.quantization, dict):
            raise ValueError("Loop quantization must be a mapping {signal: step}, e.g. {'theta': 2*math.pi/20000}")
        limits = {
            "saturation": _per_name("saturation", self.saturation, INPUT_NAMES),
            "rate_limit": _per_name("rate_limit", self.rate_limit, INPUT_NAMES),
            "dead_zone": _per_name("dead_zone", self.dead_zone, INPUT_NAMES),
            "quantization": _per_name("quantization", self.quantization, MEASURED),
            "noise": _noise(self.noise),
            "rate_estimate": _rate_estimate(self.rate_estimate),
        }
        object.__setattr__(self, "limits", limits)

    @property
    def is_ideal(self) -> bool:
        """True for the ideal loop (every field at its default): ``simulate`` runs as without a loop."""
        lim = self.limits
        return (
            self.sample_time is None
            and self.delay == 0.0
            and self.hold == "zoh"
            and not any(lim[k] for k in ("saturation", "rate_limit", "dead_zone", "quantization", "noise"))
            and lim["rate_estimate"][0] == "exact"
        )

    def describe(self) -> dict:
        """The loop as plain data (result metadata)."""
        lim = self.limits
        return {
            "sample_time": self.sample_time,
            "delay": self.delay,
            "hold": self.hold,
            "saturation": lim["saturation"],
            "rate_limit": lim["rate_limit"],
            "dead_zone": lim["dead_zone"],
            "quantization": lim["quantization"],
            "noise": {k: list(v) for k, v in lim["noise"].items()},
            "seed": self.seed,
            "rate_estimate": list(lim["rate_estimate"]),
        }

    def period(self, dt: float) -> float:
        """The sample time a run uses: T, or the output step dt for a continuous non-ideal loop."""
        return self.sample_time if self.sample_time is not None else float(dt)


def encoder(counts_per_rev: int) -> float:
    """The angle step [rad] of an encoder of ``counts_per_rev`` counts per revolution."""
    if isinstance(counts_per_rev, bool) or not isinstance(counts_per_rev, int) or counts_per_rev < 1:
        raise ValueError(f"counts_per_rev must be a positive integer, got {counts_per_rev!r}")
    return 2 * math.pi / counts_per_rev
