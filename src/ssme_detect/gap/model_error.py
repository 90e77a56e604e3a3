r"""The model-error model: a model from the inputs to the residual, with its uncertainty.

Following Ljung (1999) and Reinelt, Garulli & Ljung (2002), the residual
:math:`e = y^{real} - y^{sim}` of each output is modelled as a linear response to the
inputs plus noise; its frequency response estimates :math:`G_{true} - G_{model}`, the
error of the simulator's dynamics, by frequency. Here the model is a FIR filter of
``n_taps`` samples per input, fitted by least squares on every run (each run's means
removed):

.. math::  e(k) = \sum_{q}\sum_{i=0}^{n_b-1} g_{q,i}\, u_q(k - i) + v(k),
           \qquad \hat g = (\Phi^\top\Phi)^{-1}\Phi^\top e,
           \quad \mathrm{Cov}(\hat g) = \hat\sigma_v^2 (\Phi^\top\Phi)^{-1},

and :math:`\hat G_q(\omega) = \sum_i \hat g_{q,i} e^{-j\omega i\Delta t}`. The confidence
region of :math:`|\hat G_q|` is the band of ``level`` between the quantiles of
``n_draws`` draws of :math:`g \sim N(\hat g, \mathrm{Cov})` (the Bode plot's shaded
region). The same draws about :math:`g = 0` give the magnitude noise alone would
produce; above its ``level`` quantile, the simulator's dynamics are wrong at that
frequency beyond the noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ssme_detect.core.errors import DataError

__all__ = ["ModelErrorModel", "fit_model_error", "lag_matrix"]


@dataclass(frozen=True, eq=False)
class ModelErrorModel:
    """FIR model-error models of every output channel.

    Attributes
    ----------
    taps
        ``(p, m, n_taps)`` coefficients :math:`\\hat g`.
    freq_hz
        Frequencies ``(F,)`` of the responses.
    magnitude, lo, hi
        :math:`|\\hat G|` and its confidence band, ``(p, m, F)``.
    null_hi
        The ``level`` quantile of :math:`|\\hat G|` were the true error zero (noise alone).
    explained
        Share of each channel's residual variance the model explains ``(p,)``.
    """

    taps: np.ndarray
    freq_hz: np.ndarray
    magnitude: np.ndarray
    lo: np.ndarray
    hi: np.ndarray
    null_hi: np.ndarray
    explained: np.ndarray

    def significant(self) -> np.ndarray:
        """``(p, m, F)``: where :math:`|\\hat G|` exceeds what noise alone would give."""
        return self.magnitude > self.null_hi


def lag_matrix(u: np.ndarray, n_taps: int) -> np.ndarray:
    """The FIR regressors ``(N, m * n_taps)`` of the signals ``u`` ``(N, m)``: column
    ``q * n_taps + l`` is signal ``q`` delayed by ``l`` samples (zeros before the start)."""
    n, m = u.shape
    phi = np.zeros((n, m * n_taps))
    for q in range(m):
        for i in range(n_taps):
            phi[i:, q * n_taps + i] = u[: n - i, q]
    return phi


def fit_model_error(
    residual: np.ndarray,
    u: np.ndarray,
    dt: float,
    *,
    n_taps: int = 25,
    n_freq: int = 64,
    level: float = 0.95,
    n_draws: int = 400,
    seed: int = 0,
) -> ModelErrorModel:
    """Fit the FIR model-error model of each residual channel (see the module notes)."""
    e = np.asarray(residual, dtype=np.float64)
    uu = np.asarray(u, dtype=np.float64)
    if e.ndim == 2:
        e, uu = e[None], uu[None]
    if e.shape[:2] != uu.shape[:2]:
        raise DataError(f"residual and u must share runs and samples; got {e.shape} and {uu.shape}")
    p, m = e.shape[2], uu.shape[2]
    rows_phi, rows_e = [], []
    for i in range(e.shape[0]):
        ui = uu[i] - uu[i].mean(axis=0)
        phi = lag_matrix(ui, n_taps)
        ok = np.isfinite(e[i]).all(axis=1)
        ok[: n_taps - 1] = False  # the first taps see before the record
        ei = e[i] - np.nanmean(e[i], axis=0)
        rows_phi.append(phi[ok])
        rows_e.append(ei[ok])
    phi_all = np.concatenate(rows_phi)
    e_all = np.concatenate(rows_e)
    if phi_all.shape[0] <= phi_all.shape[1]:
        raise DataError(
            f"{phi_all.shape[0]} valid samples are too few for {phi_all.shape[1]} FIR taps"
        )
    gram = phi_all.T @ phi_all
    scale = np.sqrt(np.diag(gram))
    scale = np.where(scale > 0, scale, 1.0)
    gram_s = gram / np.outer(scale, scale)
    inv = np.linalg.pinv(gram_s) / np.outer(scale, scale)
    coef = inv @ (phi_all.T @ e_all)  # (m * n_taps, p)
    fitted = phi_all @ coef
    dof = max(phi_all.shape[0] - phi_all.shape[1], 1)
    sigma2 = ((e_all - fitted) ** 2).sum(axis=0) / dof
    var_e = e_all.var(axis=0)
    mse = ((e_all - fitted) ** 2).mean(axis=0)
    ratio = np.divide(mse, var_e, out=np.ones_like(mse), where=var_e > 0)
    explained = np.where(var_e > 0, 1.0 - ratio, 0.0)
    freq = np.linspace(0.0, 0.5 / dt, n_freq)
    basis = np.exp(-2j * np.pi * freq[:, None] * np.arange(n_taps)[None, :] * dt)  # (F, n_taps)
    rng = np.random.default_rng(seed)
    jitter = 1e-12 * float(np.trace(inv)) / inv.shape[0]
    try:
        chol = np.linalg.cholesky(0.5 * (inv + inv.T) + jitter * np.eye(inv.shape[0]))
    except np.linalg.LinAlgError:
        raise DataError(
            "the inputs do not excite the model-error fit (they are constant or move too "
            "little over the records)"
        ) from None
    taps = coef.T.reshape(p, m, n_taps)
    mag = np.abs(np.einsum("ft,pmt->pmf", basis, taps))
    lo = np.empty_like(mag)
    hi = np.empty_like(mag)
    null = np.empty_like(mag)
    a = (1.0 - level) / 2.0
    for j in range(p):
        noise = np.sqrt(sigma2[j]) * rng.standard_normal((n_draws, coef.shape[0])) @ chol.T
        resp = np.abs(np.einsum("ft,dmt->dmf", basis, (coef[:, j] + noise).reshape(-1, m, n_taps)))
        lo[j] = np.quantile(resp, a, axis=0)
        hi[j] = np.quantile(resp, 1.0 - a, axis=0)
        zero = np.abs(np.einsum("ft,dmt->dmf", basis, noise.reshape(-1, m, n_taps)))
        null[j] = np.quantile(zero, level, axis=0)
    return ModelErrorModel(taps, freq, mag, lo, hi, null, explained)
