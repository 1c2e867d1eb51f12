"""On/off states that do not flicker: a threshold pair (Schmitt trigger) and dwell times.

>>> d = Debounced(on_s=0.2, off_s=0.3)
>>> [d.update(t / 10, t >= 2) for t in range(8)]
[False, False, False, False, True, True, True, True]
"""

from __future__ import annotations

import math


class Debounced:
    """A boolean that turns on after its condition held ``on_s`` seconds and off after it
    failed ``off_s`` seconds (the latency each adds, by construction). :attr:`onset` is
    True on the update that turned it on."""

    def __init__(self, on_s: float, off_s: float) -> None:
        self.on_s, self.off_s = float(on_s), float(off_s)
        self.state = False
        self.onset = False
        self._since: float | None = None   # when the condition first differed from the state

    def update(self, t: float, condition: bool) -> bool:
        self.onset = False
        if bool(condition) == self.state:
            self._since = None
            return self.state
        if self._since is None:
            self._since = t
        if t - self._since >= (self.on_s if condition else self.off_s) - 1e-9:
            self.state, self._since = bool(condition), None
            self.onset = self.state
        return self.state

    def reset(self) -> None:
        self.state, self.onset, self._since = False, False, None


def schmitt(value: float | None, state: bool, on: float, off: float) -> bool:
    """A threshold pair: on above ``on``, off below ``off`` (``on`` > ``off``; the other way
    round for a quantity that turns on low), unchanged between; None keeps the state."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return state
    if on >= off:
        return value > on if not state else value >= off
    return value < on if not state else value <= off


#: REP-155's proxemic zones (hri_person_manager's defaults): personal up to 1.2 m, social up to 3.6 m
ZONES = (("personal", 1.2), ("social", 3.6), ("public", math.inf))
#: a distance must cross a border by this much (m) to change the zone
ZONE_MARGIN_M = 0.1


def zone(distance: float | None, previous: str = "unknown", margin: float = ZONE_MARGIN_M) -> str:
    """The proxemic zone of a distance (m), with ``margin`` of hysteresis about the borders
    from the ``previous`` zone; "unknown" without a distance.

    >>> zone(1.25, "personal"), zone(1.35, "personal"), zone(1.25, "unknown")
    ('personal', 'social', 'social')
    """
    if distance is None:
        return "unknown"
    plain = next(name for name, limit in ZONES if distance <= limit)
    names = [n for n, _ in ZONES]
    if previous not in names or plain == previous:
        return plain
    k = names.index(previous)
    lo = ZONES[k - 1][1] if k > 0 else -math.inf
    hi = ZONES[k][1]
    return previous if lo - margin <= distance <= hi + margin else plain
