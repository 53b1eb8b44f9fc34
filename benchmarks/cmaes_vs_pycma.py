"""pycma (as mubot 0.2.0 used it: BoundTransform on [0, 1], popsize 15, sigma0 0.25) against mubot's
NumPy CMA-ES (mubot.optim.cmaes), on shifted test functions in a 6-D box (trial 1's dimension) at
trial 1's budget, 1,005 evaluations (67 generations x 15), 16 seeds: the final mean's value
(maximised; optimum 0, "bound" 5.5 with four coordinates on the upper bound), median (IQR) worst.
Run: ``python benchmarks/cmaes_vs_pycma.py`` (a minute)."""
import warnings

import cma
import numpy as np

from mubot.optim import build_optimizer, optimizer_config, new_key
d, lam, gens = 6, 15, 67
shift = np.linspace(0.3, 0.8, d)
def sphere(u): return -np.sum((u - shift) ** 2, axis=-1)
def rosen(u):
    x = 4 * (u - shift) + 1  # optimum at u = shift
    return -np.sum(100 * (x[..., 1:] - x[..., :-1] ** 2) ** 2 + (1 - x[..., :-1]) ** 2, axis=-1)
def rastrigin(u):
    x = 5.12 * (u - shift)
    return -(10 * d + np.sum(x ** 2 - 10 * np.cos(2 * np.pi * x), axis=-1))
def ellipsoid(u): return -np.sum(10 ** (6 * np.arange(d) / (d - 1)) * (u - shift) ** 2, axis=-1)
def edge(u): return np.sum(u, axis=-1) - np.sum((u[..., :2] - 0.5) ** 2, axis=-1)  # 4 coords optimum on the bound
F = {"sphere": sphere, "rosenbrock": rosen, "rastrigin": rastrigin, "ellipsoid": ellipsoid, "bound": edge}
def run_pycma(f, seed):
    rng = np.random.default_rng(seed)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        es = cma.CMAEvolutionStrategy([0.5] * d, 0.25, {"popsize": lam, "bounds": [0, 1], "verbose": -9, "seed": np.nan,
                                                         "randn": lambda *s: rng.standard_normal(s)})
        for _ in range(gens):
            X = es.ask(); es.tell(X, list(-f(np.array(X))))
    return float(f(np.asarray(es.result.xfavorite)))
def run_mine(f, seed):
    _, cfg = optimizer_config({"name": "cmaes", "rollouts": lam, "sigma0": 0.25})
    opt = build_optimizer("cmaes", cfg, np.full(d, 0.5), np.full(d, 0.1), np.zeros(d), np.ones(d))
    key = new_key(seed); st = opt.init(key)
    for _ in range(gens):
        X, st = opt.ask(st, key); st = opt.tell(st, X, f(X))
    return float(f(opt.mean(st)))
print(f"{'function':<11} {'optimum':>8} {'pycma median (IQR) worst':>40} {'mubot median (IQR) worst':>40}")
best = {"sphere": 0, "rosenbrock": 0, "rastrigin": 0, "ellipsoid": 0, "bound": 5.5}
for name, f in F.items():
    cols = []
    for runner in (run_pycma, run_mine):
        v = np.array([runner(f, s) for s in range(16)])
        q1, q2, q3 = np.percentile(v, [25, 50, 75])
        cols.append(f"{q2:.3g} ({q1:.3g} to {q3:.3g}) {v.min():.3g}")
    print(f"{name:<11} {best[name]:>8} {cols[0]:>40} {cols[1]:>40}")
