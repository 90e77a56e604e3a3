r"""The diagnosis an alarm triggers: its onset, its window, and the diagnoser's answer.

A monitor hands the diagnoser the samples of one window; what the window is follows
:class:`~ssme_detect.classify.windows.AlarmWindows`, for any plant:

1. the detector alarms at sample :math:`n_a`;
2. ``delay`` samples later the onset :math:`\hat n_0` is estimated from the residual up
   to :math:`n_a + \text{delay}` (the GLR's maximum-likelihood onset over its last
   ``reach`` samples, :meth:`~ssme_detect.detect.GLR.estimate`);
3. the window is the ``length`` samples from :math:`\max(0, \hat n_0 - \text{lead})`;
   the diagnosis is made on its last sample, and is "pending" until then.

A diagnoser is anything with the attributes and the two methods of
:class:`WindowDiagnoser`; :class:`GLRWindows` supplies the onset and leaves
:meth:`~WindowDiagnoser.diagnose` to the plant's own classifier (the SSME's is
:class:`ssme_detect.ssme.monitor.DiagnoserWindows`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.detect.glr import GLR

__all__ = ["GLRWindows", "Window", "WindowDiagnoser"]


@dataclass(frozen=True, eq=False)
class Window:
    """The samples of one diagnosis window, time-first.

    Attributes
    ----------
    t_s
        ``(length,)`` sample times.
    u, y, schedule, residual
        ``(length, m)``, ``(length, p)``, ``(length, q)`` and ``(length, p)``: inputs,
        outputs, scheduling variables (``q = 0`` without) and residual (NaN where a
        sample was missing).
    alarm, onset, start
        The alarm, the onset estimate and the window's first sample (sample indices of
        the stream).
    dt
        The sample interval [s].
    """

    t_s: np.ndarray
    u: np.ndarray
    y: np.ndarray
    schedule: np.ndarray
    residual: np.ndarray
    alarm: int
    onset: int
    start: int
    dt: float


@runtime_checkable
class WindowDiagnoser(Protocol):
    """What a monitor needs of a diagnoser.

    Attributes
    ----------
    length, lead, delay
        Window length, samples kept before the onset, samples after the alarm at which
        the onset is estimated.
    reach
        Samples before the estimate's end the onset can lie (the GLR window).
    """

    length: int
    lead: int
    delay: int
    reach: int

    def onset(self, residual: np.ndarray, end: int) -> int:
        """Onset estimate (an index of ``residual``) from ``residual[: end + 1]``."""
        ...

    def diagnose(self, window: Window) -> dict[str, Any]:
        """The answer for one complete window: JSON-able, with a ``"label"`` entry."""
        ...


class GLRWindows:
    """The onset and window of :class:`~ssme_detect.classify.windows.AlarmWindows`.

    Subclasses define :meth:`diagnose`. The onset is the GLR's estimate
    (:meth:`~ssme_detect.detect.GLR.estimate`), which does not depend on the GLR's
    threshold: the alarm may come from any detector.

    Parameters
    ----------
    glr
        The GLR whose window and covariance give the onset.
    length, lead, delay
        As in :class:`WindowDiagnoser`.
    """

    def __init__(self, glr: GLR, *, length: int, lead: int, delay: int) -> None:
        if not isinstance(glr, GLR):
            raise ConfigError(f"glr must be a GLR; got {describe(glr)}")
        for name, v, lo in (("length", length, 1), ("lead", lead, 0), ("delay", delay, 0)):
            if isinstance(v, bool) or not isinstance(v, int | np.integer) or v < lo:
                raise ConfigError(f"{name} must be an integer >= {lo}; got {describe(v)}")
        if lead >= length:
            raise ConfigError(f"lead must be < length ({length}); got {lead}")
        self.glr = glr
        self.length = int(length)
        self.lead = int(lead)
        self.delay = int(delay)
        self.reach = int(glr.window)

    def onset(self, residual: np.ndarray, end: int) -> int:
        """The GLR's onset estimate from the window ending at ``end``."""
        return int(self.glr.estimate(residual, end).onset)

    def diagnose(self, window: Window) -> dict[str, Any]:  # pragma: no cover - abstract
        """The answer for a complete window (subclasses)."""
        raise NotImplementedError
