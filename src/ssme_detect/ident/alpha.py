r"""The alpha-canonical state-space form (Duyar & Merrill, eq. 3; Eldem & Duyar).

A discrete-time system with :math:`p` outputs, :math:`m` inputs and observability indices
:math:`\mu_1, \dots, \mu_p \ge 1` (:math:`n = \sum_i \mu_i`, :math:`\mu = \max_i \mu_i`) is
written

.. math::

    x(n+1) = A\,x(n) + B\,u(n), \qquad y(n) = C\,x(n),                  \quad (1, 2)

    C = [\,0 : H^{-1}\,], \qquad A = A_0 + K H C, \qquad A_0^{\mu} = 0     \quad (3)

with :math:`A_0` a strictly lower triangular matrix of zeros and ones fixed by the indices,
:math:`H` unit lower triangular and :math:`K` the deadbeat observer gain
(:math:`A - KHC = A_0`). :math:`x`, :math:`u`, :math:`y` are deviations about the
operating point ``y0``, ``u0``.

State layout: output :math:`i` owns a chain of :math:`\mu_i` states
:math:`z_{i,0}, \dots, z_{i,\mu_i-1}` (0-based here; the theory page counts from 1) with
:math:`z_{i,l+1}(n+1) = z_{i,l}(n) + \dots`; the states are ordered by their distance
:math:`d = \mu_i - 1 - l` from the chain end, largest first, and by output within one
distance, so the :math:`p` chain ends are the last :math:`p` states and
:math:`C = [0 : H^{-1}]` holds literally. Free entries: :math:`H_{ij}` (:math:`i > j`) iff
:math:`\mu_i < \mu_j`; :math:`K_{(i,l),j}` iff :math:`l < \mu_j` (0-based :math:`l`); all of
:math:`B`. See ``docs/theory/alpha-canonical.md`` for the derivation.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import scipy.linalg
import scipy.signal

from ssme_detect.core.errors import ConfigError, DataError, describe
from ssme_detect.core.validate import check_positive
from ssme_detect.residuals.schedule import ScheduledMatrices

__all__ = [
    "SCHEMA",
    "AlphaModel",
    "AlphaStructure",
    "random_alpha_model",
    "similarity_transform",
]

SCHEMA = "ssme_detect.ident.alpha_model/1"
_ZERO_TOL = 1e-12


def _frozen(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


def _as_int(name: str, value: Any, lo: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ConfigError(f"{name} must be an integer >= {lo}; got {describe(value)}")
    if value < lo:
        raise ConfigError(f"{name} must be an integer >= {lo}; got {int(value)}")
    return int(value)


def _matrix(name: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(
            f"{name} must be a real array of shape {shape}; got {describe(value)}"
        ) from None
    if a.shape != shape:
        raise ConfigError(f"{name} must have shape {shape}; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{name} must be finite (no NaN or inf)")
    return a


@dataclass(frozen=True)
class AlphaStructure:
    r"""Observability indices and input count: everything fixed before identification.

    Parameters
    ----------
    indices
        :math:`(\mu_1, \dots, \mu_p)`, each an integer >= 1.
    n_inputs
        :math:`m \ge 0`; 0 makes a time series (outputs only: the deadbeat filter is the
        one-step predictor, eqs. 7-8 with :math:`B` empty).

    Notes
    -----
    The number of free parameters is

    .. math::

        \sum_{i=1}^p \sum_{j=1}^p \min(\mu_i, \mu_j)
        + \#\{(i, j) : j < i,\ \mu_j > \mu_i\} + n m,

    which equals :math:`n(p+m)` exactly for *generic* indices (non-increasing with
    :math:`\max_i \mu_i - \min_i \mu_i \le 1`) and is smaller otherwise.
    """

    indices: tuple[int, ...]
    n_inputs: int

    def __post_init__(self) -> None:
        if isinstance(self.indices, str | bytes) or not isinstance(
            self.indices, Sequence | np.ndarray
        ):
            raise ConfigError(
                f"indices must be a sequence of integers >= 1; got {describe(self.indices)}"
            )
        if len(self.indices) == 0:
            raise ConfigError("indices must hold at least one observability index; got ()")
        idx = tuple(_as_int(f"indices[{i}]", v, 1) for i, v in enumerate(self.indices))
        object.__setattr__(self, "indices", idx)
        object.__setattr__(self, "n_inputs", _as_int("n_inputs", self.n_inputs, 0))

    # -- sizes --------------------------------------------------------------------------
    @property
    def p(self) -> int:
        """Number of outputs."""
        return len(self.indices)

    @property
    def m(self) -> int:
        """Number of inputs."""
        return self.n_inputs

    @property
    def n(self) -> int:
        r"""Number of states :math:`n = \sum_i \mu_i`."""
        return sum(self.indices)

    @property
    def mu(self) -> int:
        r""":math:`\mu = \max_i \mu_i`, the nilpotency order of :math:`A_0`."""
        return max(self.indices)

    @property
    def is_generic(self) -> bool:
        """Whether the indices are those of a generic system (then ``n_params == n(p+m)``)."""
        mu = self.indices
        ordered = all(a >= b for a, b in itertools.pairwise(mu))
        return ordered and max(mu) - min(mu) <= 1

    @property
    def n_params(self) -> int:
        """Number of free entries of ``H``, ``K`` and ``B``."""
        return int(self.h_mask.sum() + self.k_mask.sum()) + self.n * self.m

    # -- layout -------------------------------------------------------------------------
    @cached_property
    def _order(self) -> dict[tuple[int, int], int]:
        order: dict[tuple[int, int], int] = {}
        for d in range(self.mu - 1, -1, -1):
            for i, mu_i in enumerate(self.indices):
                if mu_i > d:
                    order[(i, mu_i - 1 - d)] = len(order)
        return order

    @cached_property
    def _chain_of_state(self) -> tuple[tuple[int, int], ...]:
        inv = sorted(self._order.items(), key=lambda kv: kv[1])
        return tuple(k for k, _ in inv)

    def chain_index(self, i: int, l: int) -> int:  # noqa: E741 (the paper's l)
        """State index of position ``l`` (0-based, ``mu_i - 1`` = chain end) of output ``i``."""
        i = _as_int("i", i, 0)
        if i >= self.p:
            raise ConfigError(f"i must be an output index in [0, {self.p - 1}]; got {i}")
        pos = _as_int("l", l, 0)
        if pos >= self.indices[i]:
            raise ConfigError(
                f"l must be in [0, {self.indices[i] - 1}] for output {i} "
                f"(mu_{i} = {self.indices[i]}); got {pos}"
            )
        return self._order[(i, pos)]

    @cached_property
    def chain_end_index(self) -> np.ndarray:
        """``(p,)`` state indices of the chain ends, ``n-p, ..., n-1``."""
        return _frozen(np.array([self._order[(i, mu - 1)] for i, mu in enumerate(self.indices)]))

    @cached_property
    def a0(self) -> np.ndarray:
        r"""``(n, n)`` structure matrix :math:`A_0`: ones at :math:`((i,l+1), (i,l))`."""
        a0 = np.zeros((self.n, self.n))
        for (i, pos), s in self._order.items():
            if pos + 1 < self.indices[i]:
                a0[self._order[(i, pos + 1)], s] = 1.0
        return _frozen(a0)

    @cached_property
    def k_mask(self) -> np.ndarray:
        r"""``(n, p)`` free entries of :math:`K`: :math:`(i, l), j` with :math:`l < \mu_j`."""
        mask = np.zeros((self.n, self.p), dtype=bool)
        for s, (_, pos) in enumerate(self._chain_of_state):
            mask[s] = [pos < mu_j for mu_j in self.indices]
        return _frozen(mask)

    @cached_property
    def h_mask(self) -> np.ndarray:
        r"""``(p, p)`` free entries of :math:`H`: :math:`i > j` with :math:`\mu_i < \mu_j`."""
        mu = self.indices
        mask = np.array([[j < i and mu[i] < mu[j] for j in range(self.p)] for i in range(self.p)])
        return _frozen(mask.reshape(self.p, self.p))

    def c_matrix(self, h: np.ndarray) -> np.ndarray:
        r"""Output matrix :math:`C = [0 : H^{-1}]`, ``(..., p, n)`` for ``h`` ``(..., p, p)``."""
        h = np.asarray(h, dtype=np.float64)
        if h.ndim < 2 or h.shape[-2:] != (self.p, self.p):
            raise ConfigError(f"h must have shape (..., {self.p}, {self.p}); got {describe(h)}")
        eye = np.broadcast_to(np.eye(self.p), h.shape)
        h_inv = np.linalg.solve(h, eye)
        c = np.zeros((*h.shape[:-2], self.p, self.n))
        c[..., self.n - self.p :] = h_inv
        return c

    def unpack(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Split parameter vectors ``(..., n_params)`` into ``h``, ``k``, ``b`` (see params)."""
        theta = np.asarray(theta, dtype=np.float64)
        if theta.ndim < 1 or theta.shape[-1] != self.n_params:
            raise ConfigError(
                f"theta must end with {self.n_params} parameters for indices {self.indices} "
                f"and {self.m} inputs; got {describe(theta)}"
            )
        lead = theta.shape[:-1]
        n_h, n_k = int(self.h_mask.sum()), int(self.k_mask.sum())
        h = np.broadcast_to(np.eye(self.p), (*lead, self.p, self.p)).copy()
        h[..., self.h_mask] = theta[..., :n_h]
        k = np.zeros((*lead, self.n, self.p))
        k[..., self.k_mask] = theta[..., n_h : n_h + n_k]
        b = theta[..., n_h + n_k :].reshape(*lead, self.n, self.m)
        return h, k, b


@dataclass(frozen=True, eq=False)
class AlphaModel:
    r"""A point model in alpha-canonical form, eqs. (1)-(3).

    Parameters
    ----------
    structure
        The observability indices and input count.
    k
        ``(n, p)`` deadbeat gain :math:`K`; entries outside ``structure.k_mask`` must be
        zero (to within 1e-12 of the largest entry) and are set exactly to zero.
    h
        ``(p, p)`` unit lower triangular :math:`H`; entries outside ``structure.h_mask``
        (and off the diagonal) must be zero likewise.
    b
        ``(n, m)`` input matrix :math:`B`.
    dt
        Sample interval [s].
    y0, u0
        Operating point (trim) of the outputs ``(p,)`` and inputs ``(m,)``; zeros when not
        given (always an array after construction).

    Notes
    -----
    ``simulate``, ``deadbeat_states`` and ``markov`` work in deviation variables
    :math:`y - y_0`, :math:`u - u_0`; subtract the operating point before calling them.

    ============  ==========================================
    symbol        attribute
    ============  ==========================================
    :math:`A_0`   ``a0``
    :math:`C`     ``c`` :math:`= [0 : H^{-1}]`
    :math:`L`     ``l`` :math:`= K H` (deadbeat gain on :math:`y`)
    :math:`A`     ``a`` :math:`= A_0 + L C`
    ============  ==========================================
    """

    structure: AlphaStructure
    k: np.ndarray
    h: np.ndarray
    b: np.ndarray
    dt: float = 1.0
    y0: np.ndarray | None = None
    u0: np.ndarray | None = None

    def __post_init__(self) -> None:
        st = self.structure
        if not isinstance(st, AlphaStructure):
            raise ConfigError(f"structure must be an AlphaStructure; got {describe(st)}")
        n, p, m = st.n, st.p, st.m
        k = _matrix("k", self.k, (n, p))
        h = _matrix("h", self.h, (p, p))
        b = _matrix("b", self.b, (n, m))
        if np.any(np.abs(np.diag(h) - 1.0) > _ZERO_TOL):
            raise ConfigError(f"h must have a unit diagonal; got diagonal {np.diag(h).tolist()}")
        h_fixed = ~st.h_mask & ~np.eye(p, dtype=bool)
        h_scale = max(1.0, float(np.max(np.abs(h))))
        if np.any(np.abs(h[h_fixed]) > _ZERO_TOL * h_scale):
            bad = [tuple(int(v) for v in ij) for ij in np.argwhere(np.abs(h) * h_fixed > 0)]
            raise ConfigError(
                f"h must be zero outside its free entries (below the diagonal where "
                f"mu_i < mu_j) for indices {st.indices}; got nonzero entries at {bad}"
            )
        k_scale = max(1.0, float(np.max(np.abs(k), initial=0.0)))
        if np.any(np.abs(k[~st.k_mask]) > _ZERO_TOL * k_scale):
            bad = [tuple(int(v) for v in ij) for ij in np.argwhere((k != 0) & ~st.k_mask)]
            raise ConfigError(
                f"k must be zero at the entries eq. (3) forces to zero (state (i,l), column j "
                f"with l >= mu_j) for indices {st.indices}; got nonzero entries at {bad}"
            )
        h[h_fixed] = 0.0
        np.fill_diagonal(h, 1.0)
        k[~st.k_mask] = 0.0
        y0 = np.zeros(p) if self.y0 is None else _matrix("y0", self.y0, (p,))
        u0 = np.zeros(m) if self.u0 is None else _matrix("u0", self.u0, (m,))
        for name, val in (("k", k), ("h", h), ("b", b), ("y0", y0), ("u0", u0)):
            object.__setattr__(self, name, _frozen(val))
        object.__setattr__(self, "dt", check_positive("dt", self.dt))

    # -- sizes and matrices -----------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of states."""
        return self.structure.n

    @property
    def p(self) -> int:
        """Number of outputs."""
        return self.structure.p

    @property
    def m(self) -> int:
        """Number of inputs."""
        return self.structure.m

    @property
    def a0(self) -> np.ndarray:
        r"""Structure matrix :math:`A_0` (nilpotent, :math:`A_0^\mu = 0`)."""
        return self.structure.a0

    @cached_property
    def c(self) -> np.ndarray:
        r"""Output matrix :math:`C = [0 : H^{-1}]`, eq. (3)."""
        return _frozen(self.structure.c_matrix(self.h))

    @cached_property
    def l(self) -> np.ndarray:  # noqa: E743 (the paper's L)
        r"""Deadbeat gain on the outputs, :math:`L = K H`; :math:`A - L C = A_0`."""
        return _frozen(self.k @ self.h)

    @cached_property
    def a(self) -> np.ndarray:
        r"""State matrix :math:`A = A_0 + K H C`, eq. (3)."""
        return _frozen(self.a0 + self.l @ self.c)

    @property
    def operating_point(self) -> tuple[np.ndarray, np.ndarray]:
        """``(y0, u0)`` as arrays (zeros where not given), typed without ``None``."""
        y0 = np.zeros(self.p) if self.y0 is None else self.y0
        u0 = np.zeros(self.m) if self.u0 is None else self.u0
        return y0, u0

    # -- ScheduledModel interface of ssme_detect.residuals.generators ---------------------------
    @property
    def n_states(self) -> int:
        """Number of states ``n`` (residual-generator interface)."""
        return self.n

    @property
    def n_outputs(self) -> int:
        """Number of outputs ``p`` (residual-generator interface)."""
        return self.p

    @property
    def n_inputs(self) -> int:
        """Number of inputs ``m`` (residual-generator interface)."""
        return self.m

    @property
    def needs_schedule(self) -> bool:
        """A point model ignores the schedule."""
        return False

    def scheduled(self, r: np.ndarray | None = None) -> ScheduledMatrices:
        """The matrices of the residual recursion; ``r`` is ignored."""

        y0, u0 = self.operating_point
        return ScheduledMatrices(self.a0, self.l, self.b, self.c, y0, u0)

    # -- parameters -----------------------------------------------------------------------
    def params(self) -> np.ndarray:
        """Free entries: those of ``H``, then ``K``, then ``B``, each row-major."""
        st = self.structure
        return np.concatenate([self.h[st.h_mask], self.k[st.k_mask], self.b.ravel()])

    @classmethod
    def from_params(
        cls,
        structure: AlphaStructure,
        vec: np.ndarray,
        *,
        dt: float = 1.0,
        y0: np.ndarray | None = None,
        u0: np.ndarray | None = None,
    ) -> AlphaModel:
        """Model from a parameter vector in :meth:`params` order."""
        if not isinstance(structure, AlphaStructure):
            raise ConfigError(f"structure must be an AlphaStructure; got {describe(structure)}")
        vec = np.asarray(vec, dtype=np.float64)
        if vec.shape != (structure.n_params,):
            raise ConfigError(
                f"vec must be 1-D with {structure.n_params} parameters for indices "
                f"{structure.indices} and {structure.m} inputs; got {describe(vec)}"
            )
        h, k, b = structure.unpack(vec)
        return cls(structure, k, h, b, dt=dt, y0=y0, u0=u0)

    # -- responses ------------------------------------------------------------------------
    def markov(self, n_terms: int) -> np.ndarray:
        r"""Markov parameters :math:`C A^k B`, :math:`k = 0, \dots, n_{terms} - 1`.

        Returns
        -------
        numpy.ndarray
            ``(n_terms, p, m)``; entry ``k`` is the response ``y(k+1)`` to a unit impulse
            ``u(0)`` from rest (``D = 0``).
        """
        n_terms = _as_int("n_terms", n_terms, 0)
        out = np.empty((n_terms, self.p, self.m))
        ab = self.b
        for k in range(n_terms):
            out[k] = self.c @ ab
            ab = self.a @ ab
        return out

    def _check_u(self, u: Any) -> np.ndarray:
        try:
            u = np.asarray(u, dtype=np.float64)
        except (TypeError, ValueError):
            raise DataError(f"u must be a real array; got {describe(u)}") from None
        if u.ndim not in (2, 3) or u.shape[-1] != self.m:
            raise DataError(
                f"u must have shape (n_samples, {self.m}) or (n_runs, n_samples, {self.m}); "
                f"got {describe(u)}"
            )
        if not np.all(np.isfinite(u)):
            raise DataError("u must be finite (no NaN or inf)")
        return u

    def simulate(self, u: np.ndarray, x0: np.ndarray | None = None) -> np.ndarray:
        r"""Output of the state recursion, eqs. (1)-(2), in deviation variables.

        .. math:: x(n+1) = A x(n) + B u(n), \qquad y(n) = C x(n)

        Parameters
        ----------
        u
            ``(n_samples, m)`` or ``(n_runs, n_samples, m)`` input deviations.
        x0
            Initial state ``(n,)`` (or ``(n_runs, n)``); zeros by default.

        Returns
        -------
        numpy.ndarray
            ``(n_samples, p)`` (or ``(n_runs, n_samples, p)``); ``y(n)`` is read before
            ``u(n)`` acts.
        """
        u = self._check_u(u)
        single = u.ndim == 2
        u3 = u[None] if single else u
        n_runs, n_samples = u3.shape[:2]
        x = np.zeros((n_runs, self.n))
        if x0 is not None:
            x0a = np.asarray(x0, dtype=np.float64)
            if x0a.shape not in ((self.n,), (n_runs, self.n)) or not np.all(np.isfinite(x0a)):
                raise DataError(
                    f"x0 must be a finite array of shape ({self.n},) or ({n_runs}, {self.n}); "
                    f"got {describe(x0a)}"
                )
            x = x + x0a
        y = np.empty((n_runs, n_samples, self.p))
        at, bt, ct = self.a.T, self.b.T, self.c.T
        for t in range(n_samples):
            y[:, t] = x @ ct
            x = x @ at + u3[:, t] @ bt
        return y[0] if single else y

    def deadbeat_states(self, u: np.ndarray, y: np.ndarray) -> np.ndarray:
        r"""States of the deadbeat state-variable filter, eqs. (6)-(7).

        .. math::

            x_f(n) = \sum_{i=1}^{\min(n, \mu)} A_0^{i-1}\,[L : B]
                     \begin{bmatrix} y(n-i) \\ u(n-i) \end{bmatrix}

        with :math:`L = KH`. This is the filter :math:`x_f(n+1) = A_0 x_f(n) + L y(n)
        + B u(n)` started at :math:`x_f(0) = 0`; by the nilpotency of :math:`A_0` it equals
        the true state for :math:`n \ge \mu` on noise-free data from the model.

        Parameters
        ----------
        u, y
            Input and output deviations, ``(n_samples, m)`` and ``(n_samples, p)`` (or with
            a leading run axis).

        Returns
        -------
        numpy.ndarray
            ``(n_samples, n)`` (or ``(n_runs, n_samples, n)``) filter states; the filter's
            output estimate is ``x_f @ model.c.T``, eq. (8).
        """
        u = self._check_u(u)
        try:
            y = np.asarray(y, dtype=np.float64)
        except (TypeError, ValueError):
            raise DataError(f"y must be a real array; got {describe(y)}") from None
        want = (*u.shape[:-1], self.p)
        if y.shape != want:
            raise DataError(f"y must have shape {want} to match u; got {describe(y)}")
        if not np.all(np.isfinite(y)):
            raise DataError("y must be finite (no NaN or inf)")
        w = y @ self.l.T + u @ self.b.T
        xf = np.zeros_like(w)
        n_samples = w.shape[-2]
        power = np.eye(self.n)
        for i in range(1, min(self.structure.mu, n_samples) + 1):
            xf[..., i:, :] += w[..., :-i, :] @ power.T
            power = self.a0 @ power
        return xf

    # -- conversions --------------------------------------------------------------------
    def to_scipy(self) -> scipy.signal.StateSpace:
        """``scipy.signal.StateSpace`` (discrete, ``dt``, ``D = 0``)."""
        d = np.zeros((self.p, self.m))
        return scipy.signal.StateSpace(self.a.copy(), self.b.copy(), self.c.copy(), d, dt=self.dt)

    def to_control(self) -> Any:
        """``control.StateSpace`` (python-control; discrete, ``dt``, ``D = 0``)."""
        import control

        d = np.zeros((self.p, self.m))
        return control.ss(self.a.copy(), self.b.copy(), self.c.copy(), d, self.dt)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON types (lists), with a schema tag; see :meth:`from_dict`."""
        return {
            "schema": SCHEMA,
            "indices": list(self.structure.indices),
            "n_inputs": self.m,
            "dt": self.dt,
            "k": self.k.tolist(),
            "h": self.h.tolist(),
            "b": self.b.tolist(),
            "y0": self.y0.tolist() if self.y0 is not None else None,
            "u0": self.u0.tolist() if self.u0 is not None else None,
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> AlphaModel:
        """Inverse of :meth:`to_dict`; raises DataError on a wrong schema or missing keys."""
        if not isinstance(data, Mapping):
            raise DataError(f"data must be a mapping from to_dict(); got {describe(data)}")
        if data.get("schema") != SCHEMA:
            raise DataError(f"data['schema'] must be {SCHEMA!r}; got {data.get('schema')!r}")
        need = ("indices", "n_inputs", "dt", "k", "h", "b", "y0", "u0")
        missing = [key for key in need if key not in data]
        if missing:
            raise DataError(f"data is missing keys {missing}; expected {list(need)}")
        try:
            st = AlphaStructure(tuple(data["indices"]), data["n_inputs"])
            return cls(
                st, data["k"], data["h"], data["b"], dt=data["dt"], y0=data["y0"], u0=data["u0"]
            )
        except ConfigError as exc:
            raise DataError(f"data does not describe a valid AlphaModel: {exc}") from exc


def random_alpha_model(
    structure: AlphaStructure,
    rng: np.random.Generator | int | None,
    *,
    spectral_radius: float = 0.9,
    dt: float = 1.0,
) -> AlphaModel:
    r"""A random stable model in alpha-canonical form (for tests and examples).

    The free entries of :math:`K`, :math:`H` and :math:`B` are drawn standard normal.
    Scaling :math:`K` by :math:`s` gives :math:`A(s) = A_0 + s\,KHC`, whose eigenvalues go
    to those of the nilpotent :math:`A_0` (all zero) as :math:`s \to 0`. If
    :math:`\rho(A(1))` exceeds ``spectral_radius``, :math:`s` is halved until
    :math:`\rho(A(s)) \le` ``spectral_radius`` and then bisected between the last failing
    and the passing value (40 steps), keeping the passing end; the result has
    :math:`\rho(A) \le` ``spectral_radius`` and usually close to it. Scaling keeps the
    zero pattern and the observability indices (output injection does not change them).

    Parameters
    ----------
    structure
        Indices and input count.
    rng
        A ``numpy.random.Generator`` or a seed.
    spectral_radius
        Upper bound on :math:`\max |\lambda(A)|`, in ``(0, 1]`` for a stable model.
    dt
        Sample interval [s].
    """
    if not isinstance(structure, AlphaStructure):
        raise ConfigError(f"structure must be an AlphaStructure; got {describe(structure)}")
    radius = check_positive("spectral_radius", spectral_radius)
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    st = structure
    h = np.eye(st.p)
    h[st.h_mask] = gen.standard_normal(int(st.h_mask.sum()))
    k = np.zeros((st.n, st.p))
    k[st.k_mask] = gen.standard_normal(int(st.k_mask.sum()))
    b = gen.standard_normal((st.n, st.m))
    lc = k @ h @ st.c_matrix(h)

    def rho(s: float) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(st.a0 + s * lc))))

    s_ok, s_bad = 1.0, None
    while rho(s_ok) > radius:
        s_bad, s_ok = s_ok, s_ok / 2.0
    if s_bad is not None:
        for _ in range(40):
            mid = 0.5 * (s_ok + s_bad)
            if rho(mid) <= radius:
                s_ok = mid
            else:
                s_bad = mid
    return AlphaModel(st, s_ok * k, h, b, dt=dt)


def similarity_transform(model: AlphaModel, t: np.ndarray) -> tuple[np.ndarray, ...]:
    r"""The same system in the coordinates :math:`\tilde x = T x`.

    Returns
    -------
    tuple of numpy.ndarray
        :math:`(T A T^{-1},\ T B,\ C T^{-1})`, computed with solves, not an inverse.
    """
    t = np.asarray(t, dtype=np.float64)
    if t.shape != (model.n, model.n) or not np.all(np.isfinite(t)):
        raise ConfigError(f"t must be a finite ({model.n}, {model.n}) matrix; got {describe(t)}")
    if np.linalg.matrix_rank(t) < model.n:
        raise ConfigError("t must be invertible; got a singular matrix")
    # X T = M  <=>  T^T X^T = M^T
    a_new = scipy.linalg.solve(t.T, (t @ model.a).T).T
    c_new = scipy.linalg.solve(t.T, model.c.T).T
    return a_new, t @ model.b, c_new
