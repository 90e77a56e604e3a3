r"""What is left when no named effect explains the gap: its class, and how far a
correction of that class shrinks it (a description, not a physical cause).

On the worst output's residual :math:`e = y^{real} - y^{sim}` of the calibration runs,
three corrections of increasing reach are fitted by least squares, each from the
simulator's side only (its inputs :math:`u` and outputs :math:`y^{sim}`, never the real
outputs, so that each is a simulation correction, not a one-step predictor), with
:math:`z = (y^{sim}_j - \bar y_j)/\sigma_j` the worst output standardised:

``static``
    A polynomial of the simulated output, :math:`e_k = \sum_{d=0}^{5} \alpha_d z_k^d`: a
    static output map (Wiener).
``dynamic-linear``
    A FIR filter of the inputs, :math:`e_k = \alpha_0 + \sum_q \sum_{i<L} g_{q,i}\,
    u_{q,k-i}`: wrong linear dynamics (the model-error model's form).
``dynamic-nonlinear``
    The FIR filter plus one of :math:`z^2` and one of :math:`z^3`, each over :math:`L`
    lags: a second- and third-order Volterra term, dynamics that change with the
    amplitude (a NARX model in output-error form).

:math:`L` is 25 samples. The class is the one of the smallest BIC on the calibration runs,
:math:`n \ln(\mathrm{RSS}/n) + k \ln n`; its correction is then applied to the held-out
runs and its shrink reported beside the others'. ``dependence`` is where the gap lies
(:mod:`~ssme_detect.gap.localise`): at which amplitude or level, in which runs or
stretches; for a linear-dynamic class, the band of the strongest coherence too.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from ssme_detect.gap.model_error import lag_matrix

__all__ = ["CLASSES", "N_LAGS", "describe_leftover"]

#: The lags of the FIR and Volterra terms.
N_LAGS = 25
#: The classes in order of reach.
CLASSES = ("static", "dynamic-linear", "dynamic-nonlinear")
_POLY = 5


def _regressors(kind: str, u: np.ndarray, z: np.ndarray) -> np.ndarray:
    """``(N, k)`` regressors of one run: ``u`` ``(N, m)`` centred inputs, ``z`` ``(N,)``."""
    ones = np.ones((z.shape[0], 1))
    if kind == "static":
        return np.column_stack([z**d for d in range(_POLY + 1)])
    fir = lag_matrix(u, N_LAGS)
    if kind == "dynamic-linear":
        return np.column_stack([ones, fir])
    return np.column_stack([ones, fir, lag_matrix(np.column_stack([z**2, z**3]), N_LAGS)])


Centre = tuple[np.ndarray, float, float]


def _stack(
    kind: str, u: np.ndarray, y_sim: np.ndarray, e: np.ndarray, centre: Centre
) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
    """Regressors and targets over runs, rows with a finite residual after the first lags."""
    u_mean, y_mean, y_sd = centre
    rows, targets, keep = [], [], []
    for i in range(u.shape[0]):
        z = (y_sim[i] - y_mean) / y_sd
        phi = _regressors(kind, np.nan_to_num(u[i] - u_mean), np.nan_to_num(z))
        ok = np.isfinite(e[i]) & np.isfinite(phi).all(axis=1)
        if kind != "static":
            ok[: N_LAGS - 1] = False
        rows.append(phi[ok])
        targets.append(e[i][ok])
        keep.append(ok)
    return np.concatenate(rows), np.concatenate(targets), keep


def _nrmse(e: np.ndarray, y: np.ndarray, sd: float) -> float:
    ok = np.isfinite(e) & np.isfinite(y)
    return float(np.sqrt(np.mean(e[ok] ** 2)) / sd) if ok.any() and sd > 0 else float("nan")


def describe_leftover(
    cal: tuple[np.ndarray, np.ndarray, np.ndarray],
    held: tuple[np.ndarray, np.ndarray, np.ndarray],
    channel: int,
    where: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The class of the gap left on output ``channel`` (module notes).

    Parameters
    ----------
    cal, held
        ``(real outputs, inputs, simulated outputs)`` of the calibration and held-out
        runs, ``(R, N, p)``, ``(R, N, m)``, ``(R, N, p)``.
    channel
        The output described (the worst one).
    where
        The ``where`` block, for ``dependence`` (its ``localisation`` and ``coherence``).

    Returns
    -------
    dict
        ``class``, ``dependence``, ``heldout_nrmse_before``, ``heldout_nrmse_after``,
        ``shrink_ratio``, ``label`` (that this is a description), and ``classes``: each
        class's BIC, calibration and held-out NRMSE.
    """
    real, u, y_sim = cal
    h_real, h_u, h_sim = held
    e_cal = real[..., channel] - y_sim[..., channel]
    e_held = h_real[..., channel] - h_sim[..., channel]
    ys = y_sim[..., channel]
    sd_all = float(np.nanstd(np.concatenate([real[..., channel].ravel(),
                                             h_real[..., channel].ravel()])))  # fmt: skip
    centre = (np.nanmean(u, axis=(0, 1)), float(np.nanmean(ys)), float(np.nanstd(ys)) or 1.0)
    before = _nrmse(e_held, h_real[..., channel], sd_all)
    rows: list[dict[str, Any]] = []
    for kind in CLASSES:
        phi, target, _ = _stack(kind, u, y_sim[..., channel], e_cal, centre)
        n, k = phi.shape
        if n <= 2 * k:
            continue
        coef, *_ = np.linalg.lstsq(phi, target, rcond=None)
        rss = float(((target - phi @ coef) ** 2).sum())
        crit = n * np.log(max(rss, 1e-300) / n) + k * np.log(n)
        h_phi, h_target, keep = _stack(kind, h_u, h_sim[..., channel], e_held, centre)
        left = np.full_like(e_held, np.nan)
        start = 0
        for i, ok in enumerate(keep):
            m = int(ok.sum())
            left[i][ok] = h_target[start : start + m] - h_phi[start : start + m] @ coef
            start += m
        after = _nrmse(left, h_real[..., channel], sd_all)
        rows.append({"class": kind, "bic": float(crit), "parameters": int(k),
                     "calibration_nrmse_after": float(np.sqrt(rss / n)) / sd_all,
                     "heldout_nrmse_after": after})  # fmt: skip
    if not rows:
        return {"class": None, "label": "too few samples to describe the gap left"}
    best = min(rows, key=lambda r: r["bic"])
    after = float(best["heldout_nrmse_after"])
    return {
        "class": best["class"],
        "dependence": _dependence(best["class"], where),
        "heldout_nrmse_before": before,
        "heldout_nrmse_after": after,
        "shrink_ratio": before / after if after > 0 else float("inf"),
        "label": "a description of the gap left, not a physical cause",
        "classes": rows,
    }


def _dependence(kind: str, where: Mapping[str, Any] | None) -> str:
    loc = (where or {}).get("localisation") or {}
    dim, var = loc.get("dimension"), loc.get("variable")
    text = {"amplitude": f"amplitude of {var}", "level": f"level of {var}",
            "run": f"run {loc.get('group')}", "transient": "transients",
            "steady": "steady stretches"}.get(str(dim), "spread evenly")  # fmt: skip
    if kind == "dynamic-linear":
        coh = (where or {}).get("coherence") or {}
        best = None
        for key, vals in (coh.get("by_output_input") or {}).items():
            for b, v in enumerate(vals):
                if v is not None and np.isfinite(v) and (best is None or v > best[0]):
                    best = (float(v), key, coh["bands_hz"][b])
        if best is not None:
            lo, hi = best[2]
            text += f"; frequency: coherence {best[0]:.2f} with {best[1]} at {lo:.3g}-{hi:.3g} Hz"
    return text
