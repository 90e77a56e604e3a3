"""Plants of the workflow tests (imported by name: pytest puts this folder on the path)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ssme_detect.ident import AlphaModel


@dataclass(frozen=True)
class LinearPlant:
    """A user's plant: a random stable alpha model about an operating point, as a Plant."""

    model: AlphaModel
    u0: np.ndarray
    y0: np.ndarray

    @property
    def input_names(self) -> tuple[str, ...]:
        return tuple(f"valve{i}" for i in range(self.model.m))

    @property
    def input_units(self) -> tuple[str, ...]:
        return ("%",) * self.model.m

    @property
    def output_names(self) -> tuple[str, ...]:
        return tuple(f"p{j}" for j in range(self.model.p))

    @property
    def output_units(self) -> tuple[str, ...]:
        return ("bar",) * self.model.p

    @property
    def dt(self) -> float:
        return 0.1

    def simulate(self, u: np.ndarray, *, rng: object = None) -> np.ndarray:
        u = np.asarray(u, dtype=np.float64)
        runs = u if u.ndim == 3 else u[None]
        y = np.stack([self.y0 + self.model.simulate(r - self.u0) for r in runs])
        return y if u.ndim == 3 else y[0]
