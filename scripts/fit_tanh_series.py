"""Fits the polynomial P of `autograd/src/maths/tanhf.rs`: tanh(x) = x + x^3 P(x^2) on [0, 0.625],
degree 4, for least maximum relative error (Lawson's reweighted least squares towards the
minimax fit). Prints the coefficients rounded to f32 and the fit's relative error.

    python3 scripts/fit_tanh_series.py      (needs numpy)
"""

import numpy as np

X_MAX, TERMS = 0.625, 5
x = np.linspace(1e-4, X_MAX, 20000)
t = np.tanh(x)
target = (t - x) / x**3  # what P(x^2) must be
basis = np.stack([(x * x) ** i for i in range(TERMS)], axis=1)
# An error e in P is an error x^3 e in tanh, relative x^3 e / tanh(x): weight rows by that.
w = x**3 / t
weights = np.ones_like(x)
for _ in range(60):
    s = w * np.sqrt(weights)
    c, *_ = np.linalg.lstsq(basis * s[:, None], target * s, rcond=None)
    err = np.abs((basis @ c - target) * w)
    weights *= err / err.mean()
c32 = c.astype(np.float32)
err32 = np.abs((basis @ c32.astype(np.float64) - target) * w).max()
print("P =", [float(v) for v in c32])
print(f"max relative error of the fit, f32 coefficients: {err32:.2e}")
