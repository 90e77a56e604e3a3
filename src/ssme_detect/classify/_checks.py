"""Argument checks of the classify package.

Each check raises :class:`~ssme_detect.core.errors.ConfigError` (a setting) or
:class:`~ssme_detect.core.errors.DataError` (an array) whose message names the argument,
says what was expected and shows what was received.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch

from ssme_detect.core.errors import ConfigError, DataError, describe

__all__ = [
    "check_count",
    "check_device",
    "check_labels",
    "check_matrix",
    "check_names",
    "check_severities",
    "check_window",
    "check_windows",
]


def check_count(name: str, value: Any, *, minimum: int = 1) -> int:
    """Return ``value`` as an int, or raise unless it is an integer ``>= minimum``."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ConfigError(f"{name} must be an integer >= {minimum}; got {describe(value)}")
    if value < minimum:
        raise ConfigError(f"{name} must be an integer >= {minimum}; got {int(value)}")
    return int(value)


def check_device(device: Any) -> torch.device:
    """The torch device for ``device`` ("cpu", "cuda" or "cuda:N").

    Raises
    ------
    ConfigError
        For any other value, and for CUDA when ``torch.cuda.is_available()`` is False:
        the package never falls back to the CPU silently.
    """
    if not isinstance(device, str):
        raise ConfigError(f"device must be 'cpu' or 'cuda'; got {describe(device)}")
    kind, _, index = device.partition(":")
    if kind not in ("cpu", "cuda") or (index and (kind == "cpu" or not index.isdigit())):
        raise ConfigError(f"device must be 'cpu', 'cuda' or 'cuda:N'; got {describe(device)}")
    if kind == "cuda" and not torch.cuda.is_available():
        raise ConfigError(
            f"device={device!r} was requested but torch.cuda.is_available() is False "
            f"(torch {torch.__version__}); use device='cpu'"
        )
    return torch.device(device)


def check_matrix(name: str, value: Any, *, n_rows: int | None = None) -> np.ndarray:
    """``value`` as a finite float64 array of shape ``(n, m)`` with ``n, m >= 1``."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise DataError(
            f"{name} must be a real array of shape (n, m); got {describe(value)}"
        ) from None
    if arr.ndim != 2 or arr.shape[0] < 1 or arr.shape[1] < 1:
        raise DataError(f"{name} must be a real array of shape (n, m); got {describe(arr)}")
    if n_rows is not None and arr.shape[0] != n_rows:
        raise DataError(f"{name} must have {n_rows} rows (one per window); got {arr.shape[0]}")
    if not np.isfinite(arr).all():
        row, col = np.argwhere(~np.isfinite(arr))[0]
        raise DataError(
            f"{name} must be finite; got {float(arr[row, col])!r} at row {row}, column {col}"
        )
    return arr


def check_window(name: str, value: Any, n_inputs: int, *, single: bool = False) -> np.ndarray:
    """Residual windows ``(n, n_inputs)``; with ``single``, one window ``(n_inputs,)``.

    Returns a float64 array of shape ``(n, n_inputs)`` (``n = 1`` with ``single``).
    """
    if single:
        try:
            one = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            one = None
        if one is None or one.ndim != 1:
            raise DataError(
                f"{name} must be one residual window of shape ({n_inputs},); got {describe(value)}"
            )
        value = one[None, :]
    arr = check_matrix(name, value)
    if arr.shape[1] != n_inputs:
        raise DataError(
            f"{name} has {arr.shape[1]} samples per window, but the classifier was fitted "
            f"with {n_inputs}"
        )
    return arr


def check_labels(name: str, value: Any, allowed: Sequence[str], *, n: int) -> np.ndarray:
    """``value`` as an array of ``n`` strings, each one of ``allowed``."""
    if isinstance(value, str):
        raise ConfigError(f"{name} must be a sequence of {n} labels; got the string {value!r}")
    labels = np.asarray(value, dtype=object)
    if labels.ndim != 1 or labels.shape[0] != n:
        raise DataError(f"{name} must hold {n} labels (one per window); got {describe(value)}")
    for i, lab in enumerate(labels):
        if not isinstance(lab, str) or lab not in allowed:
            raise ConfigError(
                f"{name}[{i}] must be one of {', '.join(map(repr, allowed))}; got {describe(lab)}"
            )
    return labels.astype(str)


def check_severities(name: str, value: Any) -> tuple[float, ...]:
    """Training severities (in the fault's own unit): two or more, finite, increasing."""
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise ConfigError(
            f"{name} must be a sequence of at least two severities; got {describe(value)}"
        ) from None
    if len(out) < 2 or not all(math.isfinite(v) for v in out):
        raise ConfigError(f"{name} must hold at least two finite severities; got {describe(value)}")
    if any(b <= a for a, b in itertools.pairwise(out)):
        raise ConfigError(f"{name} must be strictly increasing; got {describe(value)}")
    return out


def check_names(name: str, value: Any, *, forbidden: Sequence[str] = ()) -> tuple[str, ...]:
    """``value`` as a tuple of one or more distinct non-empty strings, none in ``forbidden``."""
    if isinstance(value, str):
        raise ConfigError(f"{name} must be a sequence of names; got the string {value!r}")
    try:
        names = tuple(value)
    except TypeError:
        raise ConfigError(f"{name} must be a sequence of names; got {describe(value)}") from None
    if not names:
        raise ConfigError(f"{name} must hold at least one name; got none")
    for n in names:
        if not isinstance(n, str) or not n:
            raise ConfigError(f"{name} must hold non-empty strings; got {describe(n)}")
        if n in forbidden:
            raise ConfigError(f"{name} must not use the reserved name {n!r}")
    if len(set(names)) != len(names):
        dup = next(n for n in names if names.count(n) > 1)
        raise ConfigError(f"{name} must be distinct; {dup!r} appears twice")
    return names


def check_windows(
    name: str,
    value: Any,
    channels: Sequence[str] | None,
    n_inputs: int | None = None,
    *,
    single: bool = False,
) -> tuple[tuple[str, ...], dict[str, np.ndarray]]:
    """Residual windows of every channel, as ``(channels, {channel: (n, m) array})``.

    ``value`` is a mapping ``{channel: windows}``, or (channels in order) a sequence of
    per-channel arrays or one array ``(n, C, m)``; with ``single``, one window per
    channel (``{channel: (m,)}``, a sequence, or ``(C, m)``). Channels of a mapping must
    be exactly ``channels`` when given (any order); unnamed channels are called "0",
    "1", ... unless ``channels`` names them. Every channel holds the same ``n`` windows
    of ``n_inputs`` samples (any one width when None).
    """
    shape = f"({'' if single else 'n, '}m)"
    if isinstance(value, Mapping):
        keyed = {str(k): v for k, v in value.items()}
        if len(keyed) != len(value):
            raise DataError(f"{name}: two channels have the same name as text; got {list(value)}")
        given = tuple(keyed)
        if channels is not None and set(given) != set(channels):
            raise DataError(f"{name} must hold the channels {list(channels)}; got {list(given)}")
        names = tuple(channels) if channels is not None else given
        parts = [keyed[c] for c in names]
    else:
        # a list or tuple of arrays is one array per channel; nested lists are one array
        if (
            isinstance(value, list | tuple)
            and value
            and all(isinstance(v, np.ndarray) for v in value)
        ):
            stacked = list(value)
        else:
            try:
                arr = np.asarray(value, dtype=np.float64)
            except (TypeError, ValueError):
                arr = None
            want = 2 if single else 3
            if arr is None or arr.ndim != want:
                raise DataError(
                    f"{name} must map each channel to windows {shape}, or be an array "
                    f"({'' if single else 'n, '}channels, m); got {describe(value)}"
                )
            stacked = [arr[c] if single else arr[:, c, :] for c in range(arr.shape[-2])]
        names = (
            tuple(channels) if channels is not None else tuple(str(i) for i in range(len(stacked)))
        )
        if len(stacked) != len(names):
            raise DataError(
                f"{name} must hold {len(names)} channels ({', '.join(names)}); got {len(stacked)}"
            )
        parts = stacked
    if not names:
        raise DataError(f"{name} must hold at least one channel; got none")
    out: dict[str, np.ndarray] = {}
    for c, part in zip(names, parts, strict=True):
        label = f"{name}[{c!r}]"
        if n_inputs is not None:
            out[c] = check_window(label, part, n_inputs, single=single)
        else:
            out[c] = check_matrix(label, part)
    first = out[names[0]]
    for c in names[1:]:
        if out[c].shape[0] != first.shape[0]:
            raise DataError(
                f"{name}[{c!r}] must hold as many windows as {name}[{names[0]!r}] "
                f"({first.shape[0]}); got {out[c].shape[0]}"
            )
        if out[c].shape[1] != first.shape[1]:
            raise DataError(
                f"{name}[{c!r}] must have as many samples per window as {name}[{names[0]!r}] "
                f"({first.shape[1]}); got {out[c].shape[1]}"
            )
    return names, out
