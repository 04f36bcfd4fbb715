"""Particle swarm optimisation (thesis Sec. 2.4.1.2, eq. 2.23/2.24), asynchronous variant.

``PSO(dim, seed, prior=None, population=None, w=0.7298, c1=1.49618, c2=1.49618, vmax=0.3)``

A swarm of ``population`` particles (default 10; the thesis used 25). Initial positions form a
Latin hypercube over ``[0, 1]^dim`` (or are drawn from ``N(prior.mean, prior.sigma)``, clipped);
prior/injected points replace the first not yet evaluated starting positions; velocities start
``U(-vmax, vmax)``. The thesis's printed eq. 2.23 repeats ``v_i(t)``; the standard form with an
inertia weight is used, ``v <- w v + c1 R1 (theta_i* - x) + c2 R2 (theta* - x)``, with Clerc's
constriction constants as defaults (the thesis's ``c1 = c2 = 2`` is one option away), velocity
clamped to ``vmax``. A particle that leaves ``[0, 1]`` is put on the boundary and loses that
velocity component, so every proposal is executable.

Asynchronous: each particle moves as soon as its own result is told (using the global best known
then), so agents never wait for a whole swarm. ``ask`` returns the positions of idle particles
only; with all particles out it returns fewer than asked (``generational = True``). Injected
points beyond the fresh particles are asked first as *scouts*: like any told point they can
improve the global best that attracts the swarm.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from services.learning.optimizers.base import Optimizer, Prior, lhs


class PSO(Optimizer):
    name = "pso"
    generational = True
    DEFAULT_PARTICLES = 10

    def __init__(
        self,
        dim: int,
        seed: int,
        prior: Prior | None = None,
        population: int | None = None,
        w: float = 0.7298,
        c1: float = 1.49618,
        c2: float = 1.49618,
        vmax: float = 0.3,
    ):
        super().__init__(dim, seed, prior, population)
        self.options = {"w": float(w), "c1": float(c1), "c2": float(c2), "vmax": float(vmax)}
        m = self.population or self.DEFAULT_PARTICLES
        if prior is not None and prior.mean is not None:
            sigma = prior.sigma or 0.2
            pos = np.clip(np.asarray(prior.mean) + sigma * self._rng.standard_normal((m, dim)), 0, 1)
        else:
            pos = lhs(self._rng, m, dim)
        self._x = pos
        self._v = self._rng.uniform(-vmax, vmax, (m, dim))
        self._pbest = pos.copy()
        self._pcost = np.full(m, np.inf)
        self._evaluated = np.zeros(m, dtype=bool)
        self._busy = np.zeros(m, dtype=bool)
        self._next = 0  # round-robin pointer over idle particles
        self._gx: np.ndarray | None = None  # global best position and cost
        self._gcost = np.inf
        self._inject(self._prior_points())

    @property
    def particles(self) -> int:
        return len(self._x)

    def _ask(self, n: int) -> list[np.ndarray]:
        out = self._pop_injected(n)  # scouts: injected points beyond the fresh particles
        m, start = self.particles, self._next
        for step in range(m):
            if len(out) == n:
                break
            i = (start + step) % m
            if not self._busy[i]:
                self._busy[i] = True
                out.append(self._x[i].copy())
                self._next = (i + 1) % m
        return out

    def _tell(
        self, xs: list[np.ndarray], costs: np.ndarray, successes: list[bool], known: list[bool]
    ) -> None:
        o = self.options
        for x, c in zip(xs, costs, strict=True):
            if c < self._gcost:
                self._gcost, self._gx = float(c), x.copy()
            hits = np.flatnonzero(self._busy & np.all(self._x == x, axis=1))
            if hits.size == 0:
                continue  # a scout or foreign point: it only informs the global best
            i = int(hits[0])
            self._busy[i] = False
            self._evaluated[i] = True
            if c < self._pcost[i]:
                self._pcost[i] = float(c)
                self._pbest[i] = x.copy()
            g = self._gx if self._gx is not None else x
            r1, r2 = self._rng.random(self.dim), self._rng.random(self.dim)
            v = o["w"] * self._v[i] + o["c1"] * r1 * (self._pbest[i] - x) + o["c2"] * r2 * (g - x)
            v = np.clip(v, -o["vmax"], o["vmax"])
            nx = x + v
            out = (nx < 0.0) | (nx > 1.0)
            v[out] = 0.0
            self._x[i] = np.clip(nx, 0.0, 1.0)
            self._v[i] = v

    def _inject(self, xs: list[np.ndarray]) -> None:
        free = [i for i in range(self.particles) if not self._evaluated[i] and not self._busy[i]]
        for i, x in zip(free, xs, strict=False):
            self._x[i] = x.copy()
        self._injected.extend(xs[len(free) :])  # beyond the fresh particles: asked first, as scouts

    def _state(self) -> dict[str, Any]:
        return {
            "x": self._x.tolist(),
            "v": self._v.tolist(),
            "pbest": self._pbest.tolist(),
            "pcost": [None if not np.isfinite(c) else float(c) for c in self._pcost],
            "evaluated": self._evaluated.tolist(),
            "busy": self._busy.tolist(),
            "next": self._next,
            "gx": None if self._gx is None else self._gx.tolist(),
            "gcost": None if self._gx is None else self._gcost,
        }

    def _load(self, algo: dict[str, Any]) -> None:
        self._x = np.asarray(algo["x"], dtype=float)
        self._v = np.asarray(algo["v"], dtype=float)
        self._pbest = np.asarray(algo["pbest"], dtype=float)
        self._pcost = np.array([np.inf if c is None else c for c in algo["pcost"]], dtype=float)
        self._evaluated = np.asarray(algo["evaluated"], dtype=bool)
        self._busy = np.asarray(algo["busy"], dtype=bool)
        self._next = int(algo["next"])
        self._gx = None if algo["gx"] is None else np.asarray(algo["gx"], dtype=float)
        self._gcost = np.inf if algo["gcost"] is None else float(algo["gcost"])
