"""A small (mu/mu_w, lambda)-CMA-ES (Hansen, "The CMA Evolution Strategy: A Tutorial", 2016).

Ask/tell interface, minimisation, full covariance; enough for the ~20 parameters of
``training.gait``. Deterministic for a given seed.
"""

from __future__ import annotations

import numpy as np


class CMAES:
    """Minimise f over R^n from ``mean`` with step size ``sigma`` (in the caller's units)."""

    def __init__(self, mean: np.ndarray, sigma: float, popsize: int | None = None, seed: int = 0) -> None:
        self.mean = np.asarray(mean, float).copy()
        n = self.n = self.mean.size
        self.sigma = float(sigma)
        self.lam = int(popsize or 4 + int(3 * np.log(n)))
        self.mu = self.lam // 2
        w = np.log(self.mu + 0.5) - np.log(np.arange(1, self.mu + 1))
        self.weights = w / w.sum()
        self.mueff = 1.0 / np.sum(self.weights**2)
        self.cc = (4 + self.mueff / n) / (n + 4 + 2 * self.mueff / n)
        self.cs = (self.mueff + 2) / (n + self.mueff + 5)
        self.c1 = 2 / ((n + 1.3) ** 2 + self.mueff)
        self.cmu = min(1 - self.c1, 2 * (self.mueff - 2 + 1 / self.mueff) / ((n + 2) ** 2 + self.mueff))
        self.damps = 1 + 2 * max(0.0, np.sqrt((self.mueff - 1) / (n + 1)) - 1) + self.cs
        self.chin = np.sqrt(n) * (1 - 1 / (4 * n) + 1 / (21 * n * n))
        self.pc = np.zeros(n)
        self.ps = np.zeros(n)
        self.C = np.eye(n)
        self.B = np.eye(n)
        self.D = np.ones(n)
        self.generation = 0
        self.rng = np.random.default_rng(seed)
        self._pending: np.ndarray | None = None

    def ask(self) -> np.ndarray:
        """(lambda, n) candidates."""
        z = self.rng.standard_normal((self.lam, self.n))
        self._pending = self.mean + self.sigma * (z * self.D) @ self.B.T
        return self._pending.copy()

    def tell(self, fitness: np.ndarray) -> None:
        """Fitness (lower is better) of the candidates of the last ``ask``."""
        if self._pending is None:
            raise RuntimeError("tell() without ask()")
        x = self._pending
        order = np.argsort(np.asarray(fitness, float))
        old = self.mean
        sel = x[order[: self.mu]]
        self.mean = self.weights @ sel
        y = (self.mean - old) / self.sigma
        inv_sqrt_c = self.B @ np.diag(1 / self.D) @ self.B.T
        self.ps = (1 - self.cs) * self.ps + np.sqrt(self.cs * (2 - self.cs) * self.mueff) * inv_sqrt_c @ y
        self.generation += 1
        hsig = np.linalg.norm(self.ps) / np.sqrt(1 - (1 - self.cs) ** (2 * self.generation)) / self.chin < 1.4 + 2 / (self.n + 1)
        self.pc = (1 - self.cc) * self.pc + hsig * np.sqrt(self.cc * (2 - self.cc) * self.mueff) * y
        art = (sel - old) / self.sigma
        self.C = ((1 - self.c1 - self.cmu) * self.C + self.c1 * (np.outer(self.pc, self.pc) + (1 - hsig) * self.cc * (2 - self.cc) * self.C)
                  + self.cmu * (art.T * self.weights) @ art)
        self.sigma *= np.exp((self.cs / self.damps) * (np.linalg.norm(self.ps) / self.chin - 1))
        self.C = np.triu(self.C) + np.triu(self.C, 1).T
        d2, self.B = np.linalg.eigh(self.C)
        self.D = np.sqrt(np.maximum(d2, 1e-20))
        self._pending = None

    def state(self) -> dict:
        """JSON-able state (mean, sigma, covariance, paths, generation) for resuming."""
        return {"mean": self.mean.tolist(), "sigma": self.sigma, "C": self.C.tolist(), "pc": self.pc.tolist(),
                "ps": self.ps.tolist(), "generation": self.generation, "popsize": self.lam}

    def load_state(self, s: dict) -> None:
        self.mean = np.array(s["mean"], float)
        self.sigma = float(s["sigma"])
        self.C = np.array(s["C"], float)
        self.pc, self.ps = np.array(s["pc"], float), np.array(s["ps"], float)
        self.generation = int(s["generation"])
        d2, self.B = np.linalg.eigh(self.C)
        self.D = np.sqrt(np.maximum(d2, 1e-20))
