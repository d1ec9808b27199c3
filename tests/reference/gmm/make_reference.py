"""Reference for softcatch's EM: scikit-learn's GaussianMixture on the same data and the same
initialisation as `Gmm::from_input_bins` (equal-count bins along column 0).

Run once, offline after installing the pinned requirements:

    python3 -m venv .venv && .venv/bin/pip install -r requirements.txt
    .venv/bin/python make_reference.py        # writes reference.json

The Rust test tests/tests/learn_gmm.rs reads reference.json; CI does not run Python.
"""

import json
from pathlib import Path

import numpy as np
import sklearn
from sklearn.mixture import GaussianMixture

REG = 1e-6
TOL = 1e-10
MAX_ITER = 2000


def bins_init(x, k, reg):
    """Equal-count bins along column 0, each bin's mean and covariance (+ reg I)."""
    n, d = x.shape
    order = np.argsort(x[:, 0], kind="stable")
    resp = np.zeros((n, k))
    for rank, i in enumerate(order):
        resp[i, rank * k // n] = 1.0
    nk = resp.sum(axis=0) + 10 * np.finfo(float).eps
    means = resp.T @ x / nk[:, None]
    covs = np.empty((k, d, d))
    for j in range(k):
        z = x - means[j]
        covs[j] = (resp[:, j][:, None] * z).T @ z / nk[j] + reg * np.eye(d)
    return nk / n, means, covs


def case(name, x, k):
    w, mu, cov = bins_init(x, k, REG)
    gm = GaussianMixture(
        n_components=k,
        covariance_type="full",
        tol=TOL,
        reg_covar=REG,
        max_iter=MAX_ITER,
        n_init=1,
        weights_init=w,
        means_init=mu,
        precisions_init=np.linalg.inv(cov),
    ).fit(x)
    return {
        "name": name,
        "components": k,
        "regularisation": REG,
        "tolerance": TOL,
        "max_iterations": MAX_ITER,
        "data": x.tolist(),
        "init": {"weights": w.tolist(), "means": mu.tolist(), "covariances": cov.tolist()},
        "result": {
            "weights": gm.weights_.tolist(),
            "means": gm.means_.tolist(),
            "covariances": gm.covariances_.tolist(),
            "iterations": int(gm.n_iter_),
            "log_likelihood": float(gm.lower_bound_),
            "converged": bool(gm.converged_),
        },
    }


def main():
    rng = np.random.default_rng(2020)
    # Three overlapping clusters in 3-D.
    centres = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, -1.0], [2.5, 0.5, 1.0]])
    x3 = np.vstack([c + rng.normal(scale=[0.4, 0.6, 0.3], size=(100, 3)) for c in centres])
    # A trajectory-like set: [s, 6 outputs] along a smooth curve with noise.
    s = rng.uniform(0.0, 0.6, size=400)
    curve = np.column_stack(
        [np.sin(6 * s), np.cos(4 * s), s**2, 6 * np.cos(6 * s), -4 * np.sin(4 * s), 2 * s]
    )
    x7 = np.column_stack([s, curve + rng.normal(scale=0.05, size=curve.shape)])
    out = {
        "generator": "tests/reference/gmm/make_reference.py",
        "sklearn": sklearn.__version__,
        "numpy": np.__version__,
        "cases": [case("clusters3d", x3, 3), case("trajectory7d", x7, 5)],
    }
    Path(__file__).with_name("reference.json").write_text(json.dumps(out) + "\n")
    for c in out["cases"]:
        r = c["result"]
        print(f'{c["name"]}: {r["iterations"]} iterations, log-likelihood {r["log_likelihood"]:.12f}')


if __name__ == "__main__":
    main()
