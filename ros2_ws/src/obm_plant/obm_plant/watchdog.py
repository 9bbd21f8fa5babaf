"""Command watchdog of the plant node: zero torque after too many periods without a valid command."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass
class Watchdog:
    """Counts consecutive control periods without a valid command; after ``limit`` of them the
    torque drops to zero (the motor drivers' safe state) until a valid command arrives again."""

    limit: int = 5
    consecutive: int = 0
    misses: int = 0
    trips: int = 0
    tripped: bool = False

    def command(self) -> None:
        self.consecutive = 0
        self.tripped = False

    def miss(self) -> bool:
        """Register a missed period; True while the watchdog holds zero torque."""
        self.misses += 1
        self.consecutive += 1
        if self.consecutive >= self.limit and not self.tripped:
            self.tripped = True
            self.trips += 1
        return self.tripped
