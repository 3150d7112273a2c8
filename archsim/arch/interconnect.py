"""Buses: per-word transfer and broadcast times.

A bus is a SimPy resource (capacity 1) in the DES, so two transfers never
overlap on it; the sender is held for the duration of its transfer (the
processors of the thesis's era move words by program, not by DMA).  A
broadcast (the array's CU sending psi, TEMP, L to all PEs, Sect. 5.3.1)
occupies the CU and the bus once, whatever the number of receivers.
"""

from __future__ import annotations

from dataclasses import dataclass

from archsim.errors import ConfigError


@dataclass(frozen=True)
class Link:
    """Costs of moving data, microseconds per word (one floating-point value)."""

    bus_word_us: float = 1.0
    broadcast_word_us: float = 1.0

    def __post_init__(self):
        for key in ("bus_word_us", "broadcast_word_us"):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and value >= 0):
                raise ConfigError(key, value, "a time >= 0 us")

    def transfer_us(self, words: int) -> float:
        """Point-to-point transfer of ``words`` words."""
        return words * self.bus_word_us

    def broadcast_us(self, words: int) -> float:
        """Broadcast of ``words`` words to every receiver at once."""
        return words * self.broadcast_word_us
