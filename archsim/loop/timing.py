"""Timing: the one seam between the architecture models and the closed loop.

The DES (``archsim.arch``) produces a :class:`Timing`; the loop
(``archsim.loop.run``) consumes it and knows nothing of processors.  A Timing can
also be given by hand (``archsim run --lag N``), as the thesis did.

Lag semantics (thesis Sect. 5.3.2): with lag ``N`` the controller at sample k
uses Theta(k-N), and the identifier's steps 1-2 use Theta(k-N') and P(k-N')
with ``N' = max(N, 1)``: the unlagged recursion (N = 0) already uses
Theta(k-1), P(k-1) in steps 1-2, and its controller waits for the fresh
Theta(k) (the array of Sect. 5.3.1: "as soon as Theta(k) is computed ...
controller can start").  N = 1 is therefore the standard identifier with a
controller that does not wait; the pipeline of Fig. 5.2 has N = 3.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

from archsim.errors import ConfigError

ID_MODES = ("skip", "period")


@dataclass(frozen=True)
class Timing:
    """How the computer's schedule reaches the control loop.

    Attributes
    ----------
    period_s : float
        Sample period T of the controller (thesis: 0.016 s).
    lag_samples : int
        Parameter lag N (see module docstring); the maximum over samples when
        ``lag_per_sample`` is given.
    lag_per_sample : tuple of int, optional
        N_k for k = 0, 1, ...; repeated cyclically past its end.  Empty means
        ``lag_samples`` every sample.
    id_every : int
        The identifier updates every M samples (end of Sect. 5.3.2); 1 = every sample.
    id_mode : {"skip", "period"}
        Reading of the reduced-rate identifier: ``skip`` = it skips updates,
        its model still discretised at T; ``period`` = its own sampling
        period is M T (it sees y, U every M samples, model discretised at M T).
    control_delay_s : float
        Torque computed from the sample at kT is applied at kT + delay.
    model_every : int
        Dual-rate computed torque (Craig 10.5): the model terms (A', B' + C' y_c)
        are refreshed every M samples; the servo part every sample.
    model_age : int
        Samples from the state the model terms are computed from to the first
        sample that uses them (dual rate: the model processor's latency, read
        from the schedule).  The loop refreshes the model at k = 0 and at
        k = A + jM (A = ``model_age``, M = ``model_every``), from the measured
        state of sample k - A (the model at k = 0 is the one of q(0), known
        before the start).  0: the model of the current sample, refreshed at
        k = jM.
    source : str
        Who made this Timing (``"by hand"``, or the architecture config).
    """

    period_s: float = 0.016
    lag_samples: int = 0
    lag_per_sample: tuple[int, ...] = field(default_factory=tuple)
    id_every: int = 1
    id_mode: str = "skip"
    control_delay_s: float = 0.0
    model_every: int = 1
    model_age: int = 0
    source: str = "by hand"

    def __post_init__(self):
        if not _finite_number(self.period_s) or not self.period_s > 0:
            raise ConfigError("--period-s", self.period_s, "a period > 0 s")
        if isinstance(self.lag_samples, bool) or not isinstance(self.lag_samples, int) or self.lag_samples < 0:
            raise ConfigError("--lag", self.lag_samples, "an integer >= 0")
        if not isinstance(self.lag_per_sample, tuple) or any(
                isinstance(n, bool) or not isinstance(n, int) or n < 0 for n in self.lag_per_sample):
            raise ConfigError("lag_per_sample", self.lag_per_sample, "integers >= 0")
        if self.lag_per_sample and self.lag_samples != max(self.lag_per_sample):
            # lag_samples is the maximum of the pattern: it sizes the history and names the bound.
            object.__setattr__(self, "lag_samples", max(self.lag_per_sample))
        if isinstance(self.id_every, bool) or not isinstance(self.id_every, int) or self.id_every < 1:
            raise ConfigError("--id-every", self.id_every, "an integer >= 1")
        if not isinstance(self.id_mode, str) or self.id_mode not in ID_MODES:
            raise ConfigError("--id-mode", self.id_mode, "one of " + ", ".join(ID_MODES))
        if not _finite_number(self.control_delay_s) or not self.control_delay_s >= 0:
            raise ConfigError("--delay-s", self.control_delay_s, "a delay >= 0 s")
        if isinstance(self.model_every, bool) or not isinstance(self.model_every, int) or self.model_every < 1:
            raise ConfigError("model_every", self.model_every, "an integer >= 1")
        if isinstance(self.model_age, bool) or not isinstance(self.model_age, int) or self.model_age < 0:
            raise ConfigError("--model-age", self.model_age, "an integer >= 0")

    def lag_at(self, k: int) -> int:
        """Parameter lag N_k at sample k."""
        if self.lag_per_sample:
            return self.lag_per_sample[k % len(self.lag_per_sample)]
        return self.lag_samples

    def model_refresh(self, k: int) -> bool:
        """Whether the model terms are refreshed at sample k (from the state of sample ``k - model_age``)."""
        return refreshes_at(k, self.model_every, self.model_age)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["lag_per_sample"] = list(self.lag_per_sample)
        return d


def refreshes_at(k: int, every: int, age: int) -> bool:
    """The model refresh rule of :class:`Timing` (``model_every``, ``model_age``); the kernel's is the same."""
    return k == 0 or (k >= age and (k - age) % every == 0)


def _finite_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
