r"""Fault signatures propagated through an identified model, for the GLR.

A fault that enters as a step at sample :math:`\theta` leaves, in a linear residual
generator, a deterministic trace :math:`G(i)\,\nu` on the residuals :math:`i` samples
later, whatever the noise. :func:`fault_signature` computes :math:`G(0), \dots,
G(M-1)` by running the model and the residual generator on the noise-free response to
a unit step in each fault direction:

* ``kind="input"``: an actuator fault, the actual input is :math:`u_0 + D\nu` while the
  generator sees the command :math:`u_0` (a stuck or offset valve); the measured output
  is the model's own response to the actual input;
* ``kind="output"``: a sensor fault, the measurement is :math:`y_0 + D\nu`.

For the state-space model (``residual="model"``, eq. 12) the input signature is the
step response of the model, :math:`G(i) = \sum_{j<i} C A^{j} B D`, growing to the DC gain;
for the deadbeat filter (``residual="filter"``, eq. 11) the estimation error obeys
:math:`e(n+1) = A_0 e(n) + B D \nu`, so the signature settles after :math:`\mu` samples
to :math:`C\sum_{j<\mu} A_0^{j} B D`; a sensor step is partly tracked by the filter and
settles, also after :math:`\mu` samples, to :math:`(I - C\sum_{j<\mu} A_0^{j} L) D`.
An input fault reaches the output one sample late, so :math:`G(0) = 0` there: the
GLR skips windows too short to carry information.

For a linked model the signature is taken at one schedule point ``r`` (the operating
point where the detector runs).
"""

from __future__ import annotations

import numpy as np

from ssme_detect.core.errors import ConfigError, describe
from ssme_detect.residuals.generators import ScheduledModel, StateSpaceModel, StateVariableFilter

__all__ = ["fault_signature"]


def fault_signature(
    model: ScheduledModel,
    *,
    window: int,
    kind: str = "input",
    residual: str = "model",
    directions: np.ndarray | None = None,
    r: np.ndarray | None = None,
) -> np.ndarray:
    """Signature :math:`G(i)` ``(window, p, q)`` of step faults in the given directions.

    Parameters
    ----------
    model
        The identified model (an :class:`~ssme_detect.ident.alpha.AlphaModel` or a
        :class:`~ssme_detect.ident.linked.LinkedModel`).
    window
        Number of samples :math:`M` of the signature (the GLR window).
    kind
        ``"input"`` (actuator) or ``"output"`` (sensor) fault.
    residual
        ``"model"`` for :math:`\\delta y_2` (eq. 12), ``"filter"`` for
        :math:`\\delta y_1` (eq. 11).
    directions
        ``(m, q)`` input or ``(p, q)`` output directions :math:`D` of the fault
        magnitude :math:`\\nu`; the identity (every channel) by default.
    r
        Schedule point ``(n_schedule,)``; required for a linked model.
    """
    if not isinstance(window, int) or window < 1:
        raise ConfigError(f"window must be an integer >= 1; got {describe(window)}")
    if kind not in ("input", "output"):
        raise ConfigError(f"kind must be 'input' or 'output'; got {describe(kind)}")
    if residual not in ("model", "filter"):
        raise ConfigError(f"residual must be 'model' or 'filter'; got {describe(residual)}")
    m, p = model.n_inputs, model.n_outputs
    size = m if kind == "input" else p
    try:
        d = np.eye(size) if directions is None else np.asarray(directions, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(
            f"directions must be a numeric matrix; got {describe(directions)}"
        ) from None
    if d.ndim == 1:
        d = d[:, None]
    if d.ndim != 2 or d.shape[0] != size or not np.all(np.isfinite(d)):
        raise ConfigError(
            f"directions must be a finite ({size}, q) matrix for a {kind} fault; got {describe(d)}"
        )
    sched = None
    if model.needs_schedule:
        if r is None:
            raise ConfigError("r (the schedule point) is required for a linked model; got None")
        sched = np.broadcast_to(np.asarray(r, dtype=np.float64), (window, np.size(r))).copy()
    mats = model.scheduled(None if sched is None else sched[0])
    y0 = np.broadcast_to(mats.y0, (p,))
    u0 = np.broadcast_to(mats.u0, (m,))
    q = d.shape[1]
    gen = StateSpaceModel(model) if residual == "model" else StateVariableFilter(model)
    out = np.empty((window, p, q))
    cmd = np.broadcast_to(u0, (window, m)).copy()
    for j in range(q):
        if kind == "input":
            actual = cmd + d[:, j]
            y = StateSpaceModel(model).run(actual, np.zeros((window, p)), sched).prediction
        else:
            y = np.broadcast_to(y0 + d[:, j], (window, p)).copy()
        out[:, :, j] = gen.run(cmd, y, sched).residual
    return out
