"""A processor's arithmetic speed: microseconds per multiply, add and divide.

The thesis's "unit of computation" is one multiplication and one addition
(Sect. 5.3.1); :meth:`OpTimes.from_unit` splits it evenly, so a step with m
multiplications and m additions costs m units, and counts a division like a
multiplication (the thesis lists its divisions under multiplications, Table 5.1).
"""

from __future__ import annotations

from dataclasses import dataclass

from archsim.algorithms.taskgraph import Ops
from archsim.errors import ConfigError


@dataclass(frozen=True)
class OpTimes:
    """Time per operation, microseconds (all >= 0)."""

    t_mul_us: float
    t_add_us: float
    t_div_us: float

    def __post_init__(self):
        for key in ("t_mul_us", "t_add_us", "t_div_us"):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and value >= 0):
                raise ConfigError(key, value, "a time >= 0 us")

    @classmethod
    def from_unit(cls, unit_us: float) -> "OpTimes":
        """One unit = one multiply + one add; a divide costs what a multiply does."""
        if not (isinstance(unit_us, (int, float)) and unit_us > 0):
            raise ConfigError("unit_us", unit_us, "a time > 0 us")
        return cls(unit_us / 2.0, unit_us / 2.0, unit_us / 2.0)

    def cost_us(self, ops: Ops) -> float:
        """Time to execute ``ops`` sequentially on this processor."""
        return ops.mult * self.t_mul_us + ops.add * self.t_add_us + ops.div * self.t_div_us
