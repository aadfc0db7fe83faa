"""Real units: a material's grains and the reduced units (σ, m, K, τ) they stand for.

The package computes in reduced units: mean diameter σ = 1, mean mass m = 1, the contact
law's energy scale K = 1, and τ = σ (m/K)^{1/2}.  A :class:`Material` says what one of
each is in SI for grains of one material: spheres of diameter d confined to a plane (the
paper's frictionless "disks" interact as spheres do, with the Hertz exponent 5/2).  Two
identical elastic spheres pressed together by δ store (Hertz; K. L. Johnson, *Contact
Mechanics*, Cambridge 1985, ch. 4)

    V(δ) = (8/15) E* √R* δ^{5/2},   E* = E / (2 (1 - ν²)),   R* = d/4,

which is the package's V = K (δ/σ)^{5/2} with σ = d and

    K = (2/15) E d³ / (1 - ν²),   m = ρ π d³ / 6,   τ = d (m/K)^{1/2}.

The map is exact for pairs of grains of one size; where the packing's sizes differ (the
jammed packings' 1:1.4 mixture) the package's law divides each overlap by that pair's
σ_ij, where Hertz's prefactor goes as √R*_ij: the map then holds for the mean pair.
Conversions are made here once, at the edges (inputs and what a user reads), never
inside a run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Material", "QUANTITIES"]

#: What :meth:`Material.to_si` and :meth:`Material.to_reduced` convert, with the SI unit of
#: each and its powers of (σ, m, τ).
QUANTITIES = {
    "length": ("m", (1, 0, 0)),
    "mass": ("kg", (0, 1, 0)),
    "time": ("s", (0, 0, 1)),
    "velocity": ("m/s", (1, 0, -1)),
    "energy": ("J", (2, 1, -2)),
    "force": ("N", (1, 1, -2)),
}


@dataclass(frozen=True)
class Material:
    """Grains of one material, and the SI value of each reduced unit.

    Its conversions go between SI and the package's reduced units (σ, m, K, τ).

    Parameters
    ----------
    youngs_modulus : float
        E, in Pa (SI; > 0).
    poisson_ratio : float
        ν, dimensionless (-1 < ν < 1/2).
    density : float
        ρ, in kg/m³ (SI; > 0).
    diameter : float
        d, the grains' mean diameter, in m (SI; > 0): one σ.
    name : str
        A label for tables and figures.

    Examples
    --------
    Steel-like spheres of 1 cm (E = 200 GPa, ν = 0.3, ρ = 7800 kg/m³): one τ is a few µs,
    one σ/τ a few km/s, so an impulse of 1e-3 σ/τ hits at a few m/s:

    >>> grains = Material(200e9, 0.3, 7800.0, 0.01, name="steel-like")
    >>> round(grains.unit("time") * 1e6, 3), round(grains.unit("velocity"))
    (3.733, 2679)
    >>> round(grains.to_reduced(2.679, "velocity"), 6)
    0.001
    """

    youngs_modulus: float
    poisson_ratio: float
    density: float
    diameter: float
    name: str = ""

    def __post_init__(self):
        checks = (("youngs_modulus", self.youngs_modulus, "a finite E > 0, in Pa"),
                  ("density", self.density, "a finite ρ > 0, in kg/m³"),
                  ("diameter", self.diameter, "a finite d > 0, in m"))
        for name, value, what in checks:
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name}={value!r} must be {what}")
        nu = self.poisson_ratio
        if not (isinstance(nu, (int, float)) and -1.0 < nu < 0.5):
            raise ValueError(f"poisson_ratio={nu!r} must be within (-1, 0.5)")

    @property
    def stiffness(self):
        """K = (2/15) E d³ / (1 - ν²), in J: one reduced unit of energy."""
        return 2.0 / 15.0 * self.youngs_modulus * self.diameter**3 / (1.0 - self.poisson_ratio**2)

    @property
    def mass(self):
        """m = ρ π d³ / 6, in kg: one reduced unit of mass (a sphere of the mean diameter)."""
        return self.density * math.pi * self.diameter**3 / 6.0

    def unit(self, quantity):
        """The SI value of one reduced unit of ``quantity`` (a key of :data:`QUANTITIES`).

        Examples
        --------
        >>> Material(1e9, 0.25, 1000.0, 0.001).unit("length")
        0.001
        """
        try:
            _, (length, mass, time) = QUANTITIES[quantity]
        except KeyError:
            raise ValueError(f"quantity={quantity!r} must be one of "
                             f"{', '.join(QUANTITIES)}") from None
        tau = self.diameter * math.sqrt(self.mass / self.stiffness)
        return self.diameter**length * self.mass**mass * tau**time

    def to_si(self, value, quantity):
        """A reduced ``value`` of ``quantity`` in SI (its unit: ``QUANTITIES[quantity][0]``)."""
        return value * self.unit(quantity)

    def to_reduced(self, value, quantity):
        """An SI ``value`` of ``quantity`` in reduced units (σ, m, K, τ)."""
        return value / self.unit(quantity)
