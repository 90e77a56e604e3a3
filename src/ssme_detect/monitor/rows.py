"""Every stream's state in the rows of shared arrays: what a monitor keeps, grows and saves.

Row ``i`` belongs to the ``i``-th stream: the generator's state :math:`x` and prediction
:math:`\\hat y`, the last inputs, outputs and scheduling variables (held over a missing
value), the detector's state arrays, and a ring of the last ``ring`` samples (time, inputs,
outputs, schedule, residual) from which the onset and the window of an alarm are read. The
rows of any subset of streams are gathered, stepped together and scattered back.
"""

from __future__ import annotations

import numpy as np

from ssme_detect.core.errors import DataError
from ssme_detect.detect.base import SequentialDetector

__all__ = ["NAMES", "StreamRows"]

NAMES = (
    "x", "yhat", "last_u", "last_y", "last_s", "ring_t", "ring_u", "ring_y", "ring_s", "ring_r",
)  # fmt: skip
"""The arrays of the rows besides the detector's."""


class StreamRows:
    """The rows of every stream (module docstring).

    Parameters
    ----------
    n_states, n_inputs, n_outputs, n_schedule
        The chain's sizes.
    detector
        Its detector (its state arrays become rows too).
    ring
        Samples kept per stream.
    capacity
        Rows allocated at first (doubled as streams arrive).
    """

    def __init__(
        self,
        n_states: int,
        n_inputs: int,
        n_outputs: int,
        n_schedule: int,
        detector: SequentialDetector,
        ring: int,
        capacity: int = 4,
    ) -> None:
        n, m, p, q, c = n_states, n_inputs, n_outputs, n_schedule, ring
        self.ring = int(ring)
        self._shapes: dict[str, tuple[int, ...]] = {
            "x": (n,), "yhat": (p,), "last_u": (m,), "last_y": (p,), "last_s": (q,),
            "ring_t": (c,), "ring_u": (c, m), "ring_y": (c, p), "ring_s": (c, q),
            "ring_r": (c, p),
        }  # fmt: skip
        self._detector = detector
        self.a: dict[str, np.ndarray] = {}
        self.det: dict[str, np.ndarray] = {}
        self.capacity = 0
        self.grow(max(1, int(capacity)))

    def grow(self, capacity: int) -> None:
        """Make room for ``capacity`` streams, keeping the rows there are."""
        old = self.capacity
        for name, shape in self._shapes.items():
            out = np.zeros((capacity, *shape))
            if old:
                out[:old] = self.a[name]
            self.a[name] = out
        fresh = self._detector.new_state(capacity)
        for key in fresh:
            if old:
                fresh[key][:old] = self.det[key]
        self.det = fresh
        self.capacity = capacity

    def fit(self, n: int) -> None:
        """Make room for ``n`` streams."""
        while n > self.capacity:
            self.grow(2 * self.capacity)

    def positions(self, first: int, last: int) -> np.ndarray:
        """Ring positions of the samples ``first..last`` of a stream."""
        return np.arange(first, last + 1) % self.ring

    def saved(self, n: int) -> dict[str, np.ndarray]:
        """The first ``n`` rows of every array (the detector's as ``det.<key>``)."""
        out = {name: self.a[name][:n].copy() for name in NAMES}
        out.update({f"det.{k}": np.asarray(v[:n], dtype=np.float64) for k, v in self.det.items()})
        return out

    def load(self, arrays: dict[str, np.ndarray], n: int) -> None:
        """Take rows :meth:`saved` gave for ``n`` streams; DataError if a shape is wrong."""
        self.fit(n)
        want = {**{k: (n, *s) for k, s in self._shapes.items()},
                **{f"det.{k}": (n, *v.shape[1:]) for k, v in self.det.items()}}  # fmt: skip
        for key, shape in want.items():
            got = arrays.get(key)
            if got is None or tuple(got.shape) != shape:
                found = None if got is None else tuple(got.shape)
                raise DataError(f"array {key!r} must be {shape}; got {found}")
        for name in NAMES:
            self.a[name][:n] = arrays[name]
        for key, val in self.det.items():
            val[:n] = arrays[f"det.{key}"].astype(val.dtype)
