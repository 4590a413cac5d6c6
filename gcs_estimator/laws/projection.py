"""Parameter projection onto physical bounds (used by the eq. (11) gradient law and the identifiers).

A :class:`ParameterBox` holds per-parameter [lower, upper] bounds (for inertia: 0 < lower < upper,
kg m²). Two operations:

* :func:`project_point` — p ← clip(p, lower, upper): the Euclidean projection onto the box (used
  after a discrete RLS step).
* :func:`project_rate` — the classic projection operator for a continuous law ṗ = f: where p sits on
  a bound and f points outward, that component of f is set to zero. With it the Lyapunov argument
  of the unprojected law still holds (the true p is inside the box, so dropping an outward component
  never increases p̃ᵀΓ⁻¹p̃ for diagonal Γ).

Pure functions; no I/O.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["ParameterBox", "inertia_box_around", "project_point", "project_rate", "project_step"]


@dataclass(frozen=True)
class ParameterBox:
    """Per-parameter bounds; ``positive=True`` (inertia) demands 0 < lower."""

    lower: tuple[float, ...]    # same unit as the parameter (kg m² for inertia)
    upper: tuple[float, ...]    # same unit, > lower
    positive: bool = True

    def __post_init__(self) -> None:
        lo = tuple(float(x) for x in self.lower)
        hi = tuple(float(x) for x in self.upper)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        if len(lo) != len(hi) or not lo:
            raise ValueError(f"ParameterBox: lower {lo} and upper {hi} must be non-empty and the same length")
        for i, (a, b) in enumerate(zip(lo, hi)):
            if not (math.isfinite(a) and math.isfinite(b) and a < b):
                raise ValueError(f"ParameterBox[{i}]: need finite lower < upper, got [{a}, {b}]")
            if self.positive and not a > 0.0:
                raise ValueError(f"ParameterBox[{i}].lower = {a} must be > 0 (inertia is positive)")
        # read-only arrays of the bounds, built once (the projections run every control step)
        for name, values in (("_lower_array", lo), ("_upper_array", hi)):
            arr = np.array(values)
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    @property
    def lower_array(self) -> np.ndarray:
        return self._lower_array

    @property
    def upper_array(self) -> np.ndarray:
        return self._upper_array

    def contains(self, p) -> bool:
        p = np.asarray(p, dtype=float)
        return bool(np.all(p >= self.lower_array) and np.all(p <= self.upper_array))


def inertia_box_around(guess_kg_m2, factor: float = 5.0) -> ParameterBox:
    """[guess/factor, guess·factor] per axis — a wide box when only a rough guess is known."""
    g = np.asarray(guess_kg_m2, dtype=float)
    if not (factor > 1.0 and np.all(g > 0.0)):
        raise ValueError(f"inertia_box_around: need guess > 0 and factor > 1, got {g.tolist()}, {factor}")
    return ParameterBox(tuple(g / factor), tuple(g * factor))


def project_point(p, box: ParameterBox) -> np.ndarray:
    """p ← clip(p, lower, upper)."""
    # = np.clip(p, lower, upper) (NaN propagates alike), without np.clip's Python-level dispatch
    return np.minimum(np.maximum(np.asarray(p, dtype=float), box._lower_array), box._upper_array)


def project_rate(p, p_dot, box: ParameterBox) -> np.ndarray:
    """ṗ with the outward components zeroed where p is on (or beyond) a bound."""
    p = np.asarray(p, dtype=float)
    d = np.array(p_dot, dtype=float)
    d[(p <= box.lower_array) & (d < 0.0)] = 0.0
    d[(p >= box.upper_array) & (d > 0.0)] = 0.0
    return d


def project_step(p, p_dot, dt_s: float, box: ParameterBox) -> np.ndarray:
    """One Euler step of the projected law, landing inside the box: clip(p + dt·Proj(ṗ))."""
    return project_point(np.asarray(p, dtype=float) + dt_s * project_rate(p, p_dot, box), box)
