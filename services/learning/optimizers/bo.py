"""Bayesian optimisation (thesis Sec. 2.4.1.1) with a feasibility model for unknown constraints.

``BayesOpt(dim, seed, prior=None, population=None, n_init=None, candidates=1000, xi=0.01,
refit_every=5)``

- Surrogate: a Gaussian process with an ARD Matérn 5/2 kernel (eq. 2.21/2.22: one length scale
  per dimension, amplitude, observation noise, constant mean via ``normalize_y``) from
  scikit-learn; hyperparameters by marginal likelihood (the thesis integrated them out by MCMC),
  re-optimised every ask up to 20 observations and then every ``refit_every`` new ones, warm
  started from the last fit.
- Unknown constraints: a Gaussian-process (least-squares) classifier, a GP on the 0/1 success
  labels whose prior mean is the observed success rate, gives ``P(success | x)`` (far from any
  data it falls back to the base rate, not to 1/2 as a Laplace GP classifier would).
  With at least two successes the regression sees failures at the worst successful cost (so it
  learns that failure regions are bad without modelling the penalty's jump) and the acquisition
  is ``EI(x) * P(success | x)`` (expected improvement over the best successful cost,
  constrained EI in place of the thesis's PESC); before that it models all (penalised) costs,
  so the failure heuristic guides the search.
- Acquisition maximised over ``candidates`` uniform points plus Gaussian perturbations
  (σ = 0.1, 0.03, 0.01) of the five best points.
- Start: ``n_init`` points (default ``max(5, dim + 1)``, thesis: 5) from a Latin hypercube, or
  around ``N(prior.mean, prior.sigma)``; prior/injected points first.
- Batches and asynchronous agents: pending points (asked, not told) enter the model as
  "kriging believer" fantasies at the predicted mean, so parallel proposals spread out.

Cost grows with the number of observations (a GP fit is cubic in it): tens of ms per trial
around 100 trials at dim 6; see ``scripts/bench_optimizers.py``.
"""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from scipy.stats import norm
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, Matern, WhiteKernel
from threadpoolctl import threadpool_limits

from services.learning.optimizers.base import Optimizer, Prior, lhs


def expected_improvement(mu: np.ndarray, sd: np.ndarray, best: float, xi: float) -> np.ndarray:
    """EI for minimisation: ``E[max(best - xi - f, 0)]`` under ``f ~ N(mu, sd^2)``."""
    sd = np.maximum(sd, 1e-12)
    z = (best - xi - mu) / sd
    return (best - xi - mu) * norm.cdf(z) + sd * norm.pdf(z)


class BayesOpt(Optimizer):
    name = "bo"
    FANTASY_POOL = 300

    def __init__(
        self,
        dim: int,
        seed: int,
        prior: Prior | None = None,
        population: int | None = None,
        n_init: int | None = None,
        candidates: int = 1000,
        xi: float = 0.01,
        refit_every: int = 5,
    ):
        super().__init__(dim, seed, prior, population)
        self.options = {
            "n_init": int(n_init if n_init is not None else max(5, dim + 1)),
            "candidates": int(candidates),
            "xi": float(xi),
            "refit_every": int(refit_every),
        }
        d = lhs(self._rng, self.options["n_init"], dim)
        if prior is not None and prior.mean is not None:
            d = np.clip(
                np.asarray(prior.mean) + (prior.sigma or 0.2) * norm.ppf(np.clip(d, 1e-6, 1 - 1e-6)), 0, 1
            )
        self._design = list(d)
        self._theta: list[float] | None = None  # regression kernel hyperparameters (log)
        self._ctheta: list[float] | None = None  # classifier kernel hyperparameters (log)
        self._fits = 0  # observations at the last hyperparameter optimisation
        self._inject(self._prior_points())

    # ---- models -----------------------------------------------------------------------------
    def _kernel(self) -> Any:
        k = ConstantKernel(1.0, (1e-3, 1e3)) * Matern(
            length_scale=np.full(self.dim, 0.3), length_scale_bounds=(1e-2, 1e1), nu=2.5
        ) + WhiteKernel(1e-3, (1e-6, 1e-1))
        return k if self._theta is None else k.clone_with_theta(np.asarray(self._theta))

    def _fit(self, X: np.ndarray, y: np.ndarray, optimise: bool) -> GaussianProcessRegressor:
        gp = GaussianProcessRegressor(
            kernel=self._kernel(),
            normalize_y=True,
            optimizer="fmin_l_bfgs_b" if optimise else None,
            random_state=int(self._rng.integers(2**31 - 1)),
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            gp.fit(X, y)
        if optimise:
            self._theta = gp.kernel_.theta.tolist()
        return gp

    def _feasibility(self, X: np.ndarray, s: np.ndarray, optimise: bool) -> GaussianProcessRegressor | None:
        """GP (least-squares) classifier: a GP on the 0/1 success labels with the success rate as
        prior mean, so unexplored regions get the base rate rather than 1/2."""
        if s.all() or not s.any():
            return None
        k = ConstantKernel(1.0, (1e-2, 1e2)) * RBF(np.full(self.dim, 0.3), (1e-2, 1e1)) + WhiteKernel(
            1e-2, (1e-4, 1.0)
        )
        if self._ctheta is not None:
            k = k.clone_with_theta(np.asarray(self._ctheta))
        gpc = GaussianProcessRegressor(
            kernel=k, normalize_y=True, optimizer="fmin_l_bfgs_b" if optimise else None
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            gpc.fit(X, s.astype(float))
        if optimise:
            self._ctheta = gpc.kernel_.theta.tolist()
        return gpc

    @staticmethod
    def p_success(model: GaussianProcessRegressor, X: np.ndarray) -> np.ndarray:
        """``P(success | x)``: probability that the latent success label exceeds 1/2."""
        mu, sd = model.predict(X, return_std=True)
        return np.asarray(norm.cdf((mu - 0.5) / np.maximum(sd, 1e-9)))

    # ---- ask/tell ---------------------------------------------------------------------------
    def _ask(self, n: int) -> list[np.ndarray]:
        out = self._pop_injected(n)
        while len(out) < n and self._design:
            out.append(self._design.pop(0))
        if len(out) < n:
            # small matrices: BLAS threads only add overhead (2-3x slower on a shared 2-core box)
            with threadpool_limits(limits=1):
                out.extend(self._acquire(n - len(out), list(self._pending) + out))
        return out

    def _acquire(self, n: int, pending: list[np.ndarray]) -> list[np.ndarray]:
        X, y, s = self._data()
        if len(y) < 2:
            return [self._rng.random(self.dim) for _ in range(n)]
        feasible_mode = s.sum() >= 2
        Xr, yr = X, (np.where(s, y, y[s].max()) if feasible_mode else y)
        n_obs = len(y)
        optimise = self._theta is None or n_obs <= 20 or n_obs - self._fits >= self.options["refit_every"]
        if optimise:
            self._fits = n_obs
        gp = self._fit(Xr, yr, optimise)
        gpc = self._feasibility(X, s, optimise) if feasible_mode else None
        best = float(y[s].min()) if feasible_mode else float(y.min())
        ystd = float(np.std(yr)) or 1.0
        xi = self.options["xi"] * ystd
        cand = self._candidates(Xr, yr)
        pof = self.p_success(gpc, cand) if gpc is not None else np.ones(len(cand))
        mu, sd = self._believer(gp, Xr, yr, pending).predict(cand, return_std=True)
        score = expected_improvement(mu, sd, best, xi) * pof
        top = np.argsort(score)[-self.FANTASY_POOL :]  # batch members are picked among these
        chosen: list[np.ndarray] = []
        for j in range(n):
            if j > 0:  # the fantasies of the points chosen so far lower sd near them
                mu_t, sd_t = self._believer(gp, Xr, yr, pending + chosen).predict(cand[top], return_std=True)
                mu[top], sd[top] = mu_t, sd_t
                score[top] = expected_improvement(mu_t, sd_t, best, xi) * pof[top]
            i = int(np.argmax(score)) if np.any(score > 0) else int(np.argmin(mu - sd))
            chosen.append(cand[i])
            score[i] = -np.inf
        return chosen

    @staticmethod
    def _believer(
        gp: GaussianProcessRegressor, X: np.ndarray, y: np.ndarray, fantasy: list[np.ndarray]
    ) -> GaussianProcessRegressor:
        """Kriging believer: the model with pending points observed at their predicted mean."""
        if not fantasy:
            return gp
        F = np.asarray(fantasy)
        model = GaussianProcessRegressor(kernel=gp.kernel_, normalize_y=True, optimizer=None)
        return model.fit(np.vstack([X, F]), np.concatenate([y, gp.predict(F)]))

    def _candidates(self, X: np.ndarray, y: np.ndarray) -> np.ndarray:
        parts = [self._rng.random((self.options["candidates"], self.dim))]
        for x in X[np.argsort(y, kind="stable")[:5]]:
            for sigma in (0.1, 0.03, 0.01):
                parts.append(x + sigma * self._rng.standard_normal((30, self.dim)))
        return np.clip(np.vstack(parts), 0.0, 1.0)

    def _tell(
        self, xs: list[np.ndarray], costs: np.ndarray, successes: list[bool], known: list[bool]
    ) -> None:
        return None  # the model is refitted from the history at the next ask

    # ---- state ------------------------------------------------------------------------------
    def _state(self) -> dict[str, Any]:
        return {
            "design": [d.tolist() for d in self._design],
            "theta": self._theta,
            "ctheta": self._ctheta,
            "fits": self._fits,
        }

    def _load(self, algo: dict[str, Any]) -> None:
        self._design = [np.asarray(d, dtype=float) for d in algo["design"]]
        self._theta = algo["theta"]
        self._ctheta = algo["ctheta"]
        self._fits = int(algo["fits"])
