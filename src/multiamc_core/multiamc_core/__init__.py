"""Middleware-free mathematics of multi-estimator adaptive mixing control.

Polynomials are numpy arrays of coefficients in descending powers of z
(``[1, a1, a2]`` is ``z**2 + a1 z + a2``), the convention of scipy.signal.
Every stateful object is vectorised over a leading batch of independent runs.
"""
