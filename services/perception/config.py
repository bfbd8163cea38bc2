"""The perception service's settings: loaded once at start and checked there."""

from __future__ import annotations

from dataclasses import dataclass, field

from shared.colors import COLORS
from services.perception.core import ColorNamer, PerceptionParams


class ConfigError(ValueError):
    pass


@dataclass(frozen=True)
class PerceptionConfig:
    params: PerceptionParams = field(default_factory=PerceptionParams)
    light_gain: float = 1.28
    light_offset: float = 0.036
    """A top face of sRGB colour c looks clip(gain * c + offset) under the cell's lights: the
    camera's colour calibration, measured once on the tuning scenes (seeds 0..3: mean colour
    of the tops of each colour word against the table), never on the scenes reported."""
    rate_hz: float = 2.0
    """Frames asked of the sim per wall-clock second when it does not stream."""
    words: tuple[str, ...] = ()
    """Colour words to name with; empty: every word of shared/colors.py's table."""

    def namer(self, words=None) -> ColorNamer:
        return ColorNamer.build(words or self.words or tuple(COLORS), self.light_gain,
                                self.light_offset, self.params.color_radius)

    def check(self) -> "PerceptionConfig":
        problems = []
        if not 0.1 <= self.light_gain <= 10:
            problems.append(f"light_gain {self.light_gain} outside 0.1 .. 10")
        if self.rate_hz < 0:
            problems.append("rate_hz must not be negative")
        unknown = [w for w in self.words if w not in COLORS]
        if unknown:
            problems.append(f"colour words not in shared/colors.py: {', '.join(unknown)}")
        if problems:
            raise ConfigError("; ".join(problems))
        return self
