"""Uninformed samplers: uniform random search (the baseline) and Latin hypercube sampling.

``RandomSearch(dim, seed, prior=None, population=None)``
    Uniform points in ``[0, 1]^dim``; prior points (``Prior.points`` / ``inject``) come first.
``LatinHypercube(dim, seed, prior=None, population=None)``
    Thesis Sec. 2.4.1.4: successive Latin hypercube designs of ``population`` points
    (default 130, one design over a whole usual experiment; the thesis used 75). A design is
    handed out in random order, and a new one is drawn when it is used up.
Neither learns from results; both record them for ``best``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from services.learning.optimizers.base import Optimizer, Prior, lhs


class RandomSearch(Optimizer):
    name = "random"

    def __init__(self, dim: int, seed: int, prior: Prior | None = None, population: int | None = None):
        super().__init__(dim, seed, prior, population)
        self._inject(self._prior_points())

    def _ask(self, n: int) -> list[np.ndarray]:
        out = self._pop_injected(n)
        out.extend(self._rng.random(self.dim) for _ in range(n - len(out)))
        return out

    def _tell(
        self, xs: list[np.ndarray], costs: np.ndarray, successes: list[bool], known: list[bool]
    ) -> None:
        return None


class LatinHypercube(Optimizer):
    name = "lhs"
    DEFAULT_DESIGN = 130

    def __init__(self, dim: int, seed: int, prior: Prior | None = None, population: int | None = None):
        super().__init__(dim, seed, prior, population)
        self._design: list[np.ndarray] = []
        self._inject(self._prior_points())

    @property
    def design_size(self) -> int:
        return self.population or self.DEFAULT_DESIGN

    def _ask(self, n: int) -> list[np.ndarray]:
        out = self._pop_injected(n)
        while len(out) < n:
            if not self._design:
                self._design = list(lhs(self._rng, self.design_size, self.dim))
            out.append(self._design.pop(0))
        return out

    def _tell(
        self, xs: list[np.ndarray], costs: np.ndarray, successes: list[bool], known: list[bool]
    ) -> None:
        return None

    def _state(self) -> dict[str, Any]:
        return {"design": [d.tolist() for d in self._design]}

    def _load(self, algo: dict[str, Any]) -> None:
        self._design = [np.asarray(d, dtype=float) for d in algo["design"]]
