"""One-term Prony series on the hereditary integral, with a recursive exponential update.

Normalised relaxation function gamma(t) = 1 - g (1 - exp(-t / tau)).  The stress is the
hereditary integral of the elastic (instantaneous) stress S_e,

    S(t) = int gamma(t - s) dS_e(s) = (1 - g) S_e(t) + g H(t),
    H(t) = int exp(-(t - s) / tau) dS_e(s),

and H is advanced exactly for an S_e that varies linearly within a step:
H_{n+1} = exp(-dt/tau) H_n + (1 - exp(-dt/tau)) / (dt/tau) (S_e,{n+1} - S_e,n).
Volumetric relaxation is absent (k = 0 in the paper): the membrane is incompressible and the
in-plane stress is all deviatoric, so the series acts on the whole membrane stress.
"""

from __future__ import annotations

import numpy as np


class Prony:
    """State of the hereditary integral for stresses of any shape ``[..]``.

    ``g`` relaxation ratio in [0, 1), ``tau`` relaxation time (s), ``dt`` the fixed step (s).
    ``s_e0`` is the elastic stress of the initial state; ``relaxed=True`` means that state has
    been held long enough to relax fully (H = 0, stress (1 - g) S_e0), ``False`` that it was
    applied just now (H = S_e0, stress S_e0).
    """

    def __init__(
        self, g: float, tau: float, dt: float, s_e0: np.ndarray, relaxed: bool = True
    ) -> None:
        if not 0.0 <= g < 1.0:
            raise ValueError(f"prony g must lie in [0, 1), got {g}")
        if tau <= 0 or dt <= 0:
            raise ValueError("prony tau and dt must be positive")
        self.g = float(g)
        x = dt / tau
        self.decay = float(np.exp(-x))
        self.ramp = float(-np.expm1(-x) / x)  # (1 - e^-x) / x, accurate for small x
        self.s_e = np.array(s_e0, dtype=float)
        self.h = np.zeros_like(self.s_e) if relaxed else self.s_e.copy()

    def stress(self) -> np.ndarray:
        """Current total stress, the shape of S_e."""
        return (1.0 - self.g) * self.s_e + self.g * self.h

    def step(self, s_e_new: np.ndarray) -> np.ndarray:
        """Advance by one step to the elastic stress ``s_e_new``; returns the total stress."""
        self.h *= self.decay
        self.h += self.ramp * (s_e_new - self.s_e)
        self.s_e = s_e_new
        return self.stress()
