"""Manipulators only write: they set inputs before a macro step.

Manipulator protocol, called by the execution::

    1. start(view)             after the slaves are instantiated, before initialization ends
                               (view: a cosim.view.ExecutionView, all a manipulator sees)
    2. before_step(k, t)       before every step the algorithm takes from k, at t = t(k) [s];
                               k grows by what each step took (one base step or more)
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from .system import InputProfile, Interpolation, split_ref
from .view import ExecutionView


class Manipulator(Protocol):
    def start(self, view: ExecutionView) -> None: ...
    def before_step(self, k: int, t: float) -> None: ...


class ProfileDriver:
    """Drives one input from an :class:`~cosim.system.InputProfile` time table.

    Before the first point the first value holds, after the last the last value; between
    points the value is linear (exactly ``numpy.interp``'s) or the last point's passed
    (``previous``). The input is set only at the communication points the execution
    reaches (``before_step``) where its component steps (``k`` divisible by its factor).

    The table is held as arrays and evaluated at an index that advances with time: a step
    costs O(1) when it passes at most one point, else a binary search, O(log n); never a
    copy of the table.
    """

    def __init__(self, profile: InputProfile) -> None:
        self.profile = profile
        self._times = np.asarray(profile.times, dtype=float)
        self._values = np.asarray(profile.values, dtype=float)
        self._previous = profile.interpolation is Interpolation.PREVIOUS
        self._i = 0  #: the last point at or before the time last asked for (or 0)

    def _index(self, t: float) -> int:
        """The last i with times[i] <= t, or -1 when t is before the first point."""
        times, i, n = self._times, self._i, len(self._times)
        if times[i] <= t:  # the usual case: time stays or moves one point on
            if i + 1 >= n or times[i + 1] > t:
                return i
            if i + 2 >= n or times[i + 2] > t:
                self._i = i + 1
                return i + 1
        # more than one point passed (a dense table), or time went back: a binary search
        i = int(np.searchsorted(times, t, side="right")) - 1
        self._i = max(i, 0)
        return i

    def value(self, t: float) -> float:
        """The profile's value at ``t`` [s]."""
        if self._previous:
            return float(self._values[max(self._index(t + 1e-12), 0)])
        i = self._index(t)
        if i < 0:
            return float(self._values[0])
        if i + 1 >= len(self._times):
            return float(self._values[-1])
        # the two points around t, through numpy.interp itself: the same bits as over the whole table
        return float(np.interp(t, self._times[i : i + 2], self._values[i : i + 2]))

    def start(self, view: ExecutionView) -> None:
        """Make the target's writer and set its value at the view's time (t0)."""
        comp, var = split_ref(self.profile.target)
        self._factor = view.factors[comp]
        self._accessor = view.writer(comp, [var])
        self._integer = view.variable(comp, var).kind == "int"
        self._set(view.time)

    def _set(self, t: float) -> None:
        v = self.value(t)
        self._accessor.set([round(v) if self._integer else v])

    def before_step(self, k: int, t: float) -> None:
        if k % self._factor == 0:
            self._set(t)
