r"""An amplitude-dependent stiffness: a cubic force of an output fed back to an input.

A hardening (or softening) spring adds to the linear restoring force :math:`k_1 y` a
term :math:`k_3 y^3`; for a simulator that is linear in its state, that is the input
:math:`u_q` less a force of the output :math:`y_j`:

.. math::

    x_{k+1} = A x_k + B\,\bigl(u_k - \bar u - e_q f_k\bigr), \qquad
    y_k = \bar y + C x_k, \qquad
    f_k = c\,\operatorname{clip}\bigl(y_{j,k} - \bar y_j^{sim}, \pm L\bigr)^3,

from the linear steady state of :math:`u_0` (as
:meth:`~ssme_detect.workflow.model.PlantModel.simulate`). The force depends on the output
at the same sample, which :math:`C x_k` gives before the input acts (the model is strictly
proper), so the loop needs no iteration; the clip :math:`L` (ten times the simulated
output's largest excursion) keeps a softening spring that would run away finite, and
far off the data. A simulated trajectory cannot be re-fed instead: at a lightly damped
resonance that fixed-point iteration diverges at any useful :math:`c`.

Only a simulator that exposes its state-space form (:class:`StateSpace`, e.g. an
identified :class:`~ssme_detect.workflow.model.PlantModel`) can test it; for others the
candidate is listed as untested.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numba import njit

from ssme_detect.core.errors import DataError

__all__ = ["CLIP_FACTOR", "FeedbackTerm", "StateSpace", "simulate_feedback"]

#: The force's output excursion is clipped at this many times the largest simulated one.
CLIP_FACTOR = 10.0


@dataclass(frozen=True, eq=False)
class StateSpace:
    """A discrete, strictly proper linear model about its operating point."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    u_bar: np.ndarray
    y_bar: np.ndarray


@dataclass(frozen=True)
class FeedbackTerm:
    """The force :math:`c\\,\\operatorname{clip}(y_j - m, \\pm L)^3` subtracted from input
    ``q``."""

    input_index: int
    output_index: int
    coef: float
    centre: float
    limit: float


@njit(cache=True)
def _loop(
    a: np.ndarray, b: np.ndarray, c: np.ndarray, y_bar: np.ndarray, du: np.ndarray,
    x0: np.ndarray, q: np.ndarray, j: np.ndarray, coef: np.ndarray, centre: np.ndarray,
    limit: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """The recursion of the module notes, compiled: ``du`` ``(R, N, m)`` the inputs about
    the operating point, ``x0`` ``(R, n)`` the initial states, term ``t`` the force
    ``coef[t] clip(y[j[t]] - centre[t], +-limit[t])**3`` on input ``q[t]``."""
    r, steps, m = du.shape
    n, p = a.shape[0], c.shape[0]
    y = np.empty((r, steps, p))
    v = np.empty(m)
    for i in range(r):
        x = x0[i].copy()
        for k in range(steps):
            for o in range(p):
                acc = y_bar[o]
                for s in range(n):
                    acc += c[o, s] * x[s]
                y[i, k, o] = acc
            for s in range(m):
                v[s] = du[i, k, s]
            for t in range(q.shape[0]):
                dev = min(max(y[i, k, j[t]] - centre[t], -limit[t]), limit[t])
                v[q[t]] -= coef[t] * dev * dev * dev
            nxt = np.zeros(n)
            for s in range(n):
                acc = 0.0
                for z in range(n):
                    acc += a[s, z] * x[z]
                for z in range(m):
                    acc += b[s, z] * v[z]
                nxt[s] = acc
            x = nxt
    return y


def simulate_feedback(ss: StateSpace, u: np.ndarray, terms: Sequence[FeedbackTerm]) -> np.ndarray:
    """The outputs ``(R, N, p)`` for inputs ``u`` ``(R, N, m)`` with the forces ``terms``
    (module notes)."""
    uu = np.asarray(u, dtype=np.float64)
    if uu.ndim != 3 or uu.shape[2] != ss.b.shape[1]:
        raise DataError(f"u must be (n_runs, n_samples, {ss.b.shape[1]}); got {uu.shape}")
    a = np.ascontiguousarray(ss.a, dtype=np.float64)
    b = np.ascontiguousarray(ss.b, dtype=np.float64)
    c = np.ascontiguousarray(ss.c, dtype=np.float64)
    du = np.ascontiguousarray(uu - ss.u_bar)
    x0 = np.linalg.solve(np.eye(a.shape[0]) - a, b @ du[:, 0].T).T  # the linear steady state
    return _loop(
        a, b, c, np.asarray(ss.y_bar, dtype=np.float64), du, np.ascontiguousarray(x0),
        np.array([t.input_index for t in terms], dtype=np.int64),
        np.array([t.output_index for t in terms], dtype=np.int64),
        np.array([t.coef for t in terms], dtype=np.float64),
        np.array([t.centre for t in terms], dtype=np.float64),
        np.array([t.limit for t in terms], dtype=np.float64),
    )  # fmt: skip
