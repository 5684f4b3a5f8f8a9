"""Sun-flux histories S(t), W/m².

The paper applies one step S = 0 → S0 at t = 0 (sunrise).  Here any history
is allowed; the propagators hold the flux over each step at its value at the
step's start (right limit, so a step at t_k acts from t_k on).

* :class:`FluxSchedule` piecewise-linear flux with jumps: sunrise, sunset,
  eclipses, penumbra ramps;
* :class:`OrbitSun` circular orbit with a cylindrical or conical Earth
  shadow; the conical shadow gives the penumbra from the overlap of the
  solar and Earth discs.

The flux is taken normal to the appendage's upper surface (the paper's
assumption, "Thermal–Structural Analysis"), so S = S0 × illumination.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MU_EARTH = 3.986004418e14
"""Earth's gravitational parameter, m³/s²."""
R_EARTH = 6378137.0
"""Earth's equatorial radius, m."""
R_SUN = 6.957e8
"""Nominal solar radius, m (IAU 2015)."""
AU = 1.495978707e11
"""Astronomical unit, m."""


class FluxSchedule:
    """Piecewise-linear S(t) through breakpoints (t_i, S_i); repeated t_i make jumps.

    Before the first breakpoint the flux is S_0 of the first point; after the
    last one it stays at the last value.  ``S(t)`` returns the right limit at
    a jump.
    """

    def __init__(self, times, values):
        t = np.asarray(times, dtype=float)
        s = np.asarray(values, dtype=float)
        if t.ndim != 1 or t.shape != s.shape or t.size == 0:
            raise ValueError("flux schedule needs equal-length 1-D times and values")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(s))):
            raise ValueError("flux schedule times and values must be finite")
        if np.any(np.diff(t) < 0):
            raise ValueError("flux schedule times must be non-decreasing")
        if np.any(s < 0):
            raise ValueError("flux values must be >= 0 W/m^2")
        self.t, self.s = t, s

    @classmethod
    def constant(cls, S: float) -> FluxSchedule:
        """Constant flux.

        Parameters
        ----------
        S : float
            The flux, W/m² (≥ 0).

        Returns
        -------
        FluxSchedule
        """
        return cls([0.0], [S])

    @classmethod
    def sunrise(cls, S0: float, t_on: float = 0.0) -> FluxSchedule:
        """The paper's step (eclipse exit).

        Parameters
        ----------
        S0 : float
            Full-sun flux, W/m².
        t_on : float
            Time of the step, s.

        Returns
        -------
        FluxSchedule
            S = 0 for t < t_on, S = S0 after.
        """
        return cls([t_on, t_on], [0.0, S0])

    @classmethod
    def eclipses(cls, S0: float, events, ramp: float = 0.0, start_lit: bool = False) -> FluxSchedule:
        """Alternating sunrise/sunset at the event times, each a linear ramp.

        Parameters
        ----------
        S0 : float
            Full-sun flux, W/m².
        events : iterable of float
            The ramp start times, s.
        ramp : float
            Duration of each ramp (the penumbra), s, ≥ 0.
        start_lit : bool
            Whether the run starts in sunlight (the first event is then a sunset).

        Returns
        -------
        FluxSchedule
        """
        if ramp < 0:
            raise ValueError(f"ramp must be >= 0 s, got {ramp}")
        lit = start_lit
        t, s = [], []
        for te in sorted(float(e) for e in events):
            level = S0 if lit else 0.0
            lit = not lit
            t += [te, te + ramp]
            s += [level, S0 if lit else 0.0]
        if not t:
            return cls.constant(S0 if start_lit else 0.0)
        return cls(t, s)

    def __call__(self, t) -> np.ndarray:
        """S at times t (right limit at jumps), W/m²."""
        t = np.asarray(t, dtype=float)
        i = np.searchsorted(self.t, t, side="right")
        inside = (i > 0) & (i < self.t.size)
        out = np.where(i == 0, self.s[0], self.s[-1])
        j = np.clip(i, 1, self.t.size - 1)
        t0, t1 = self.t[j - 1], self.t[j]
        s0, s1 = self.s[j - 1], self.s[j]
        span = np.where(t1 > t0, t1 - t0, 1.0)
        interp = s0 + (s1 - s0) * np.clip((t - t0) / span, 0.0, 1.0)
        return np.where(inside, interp, out)


def _disc_overlap(r1: float, r2: float, d: float) -> float:
    """Area of intersection of two discs of angular radii r1, r2 at separation d (small angles)."""
    if d >= r1 + r2:
        return 0.0
    if d <= abs(r1 - r2):
        return math.pi * min(r1, r2) ** 2
    a1 = r1 * r1 * math.acos((d * d + r1 * r1 - r2 * r2) / (2 * d * r1))
    a2 = r2 * r2 * math.acos((d * d + r2 * r2 - r1 * r1) / (2 * d * r2))
    k = 0.5 * math.sqrt((-d + r1 + r2) * (d + r1 - r2) * (d - r1 + r2) * (d + r1 + r2))
    return a1 + a2 - k


@dataclass(frozen=True)
class OrbitSun:
    """Sun flux on a circular orbit.

    altitude (m), beta angle (deg, sun elevation above the orbit plane), S0
    (W/m²), start_phase (deg, orbit angle from orbit noon at t = 0) and the
    shadow model, ``"cylindrical"`` (sharp) or ``"conical"`` (penumbra).
    """

    altitude: float
    beta_deg: float = 0.0
    S0: float = 1367.0
    start_phase_deg: float = 0.0
    shadow: str = "conical"

    def __post_init__(self):
        if not (math.isfinite(self.altitude) and self.altitude > 0):
            raise ValueError(f"altitude must be > 0 m, got {self.altitude}")
        if not -90.0 <= self.beta_deg <= 90.0:
            raise ValueError(f"beta angle must be in [-90, 90] deg, got {self.beta_deg}")
        if self.shadow not in ("cylindrical", "conical"):
            raise ValueError(f"shadow must be 'cylindrical' or 'conical', got {self.shadow!r}")

    @property
    def radius(self) -> float:
        """Orbit radius, m."""
        return R_EARTH + self.altitude

    @property
    def period(self) -> float:
        """Orbit period, s."""
        return 2.0 * math.pi * math.sqrt(self.radius**3 / MU_EARTH)

    def sun_vector(self) -> tuple[float, float, float]:
        """The unit vector towards the sun in the orbit's inertial frame N, the one the shadow model assumes.

        N is the orbit's frame: the orbit lies in the N1–N2 plane with orbit noon on the N1 side, so the sun
        is (cos β, 0, sin β) and the satellite–sun angle ψ has cos ψ = cos β cos u.  The sun's own motion
        (about 1°/day) is neglected.  The batch 3-axis run, the live 3-axis plant (``sun.mode: orbit`` with
        ``sun.frame: inertial``) and the ``sun_source`` node all take the sun from here.

        Returns
        -------
        tuple of 3 floats
            (cos β, 0, sin β).
        """
        beta = math.radians(self.beta_deg)
        return math.cos(beta), 0.0, math.sin(beta)

    def illumination(self, t: float) -> float:
        """Visible fraction of the solar disc.

        Parameters
        ----------
        t : float
            Time, s: the orbit angle from noon is ``start_phase_deg`` + 360° t / :attr:`period`.

        Returns
        -------
        float
            0 (umbra) to 1 (full sun); with the cylindrical shadow 0 or 1.
        """
        u = math.radians(self.start_phase_deg) + 2.0 * math.pi * t / self.period
        beta = math.radians(self.beta_deg)
        # angle between the satellite position and the sun direction
        cos_psi = math.cos(beta) * math.cos(u)
        a = self.radius
        if self.shadow == "cylindrical":
            behind = cos_psi < 0.0 and a * math.sqrt(max(0.0, 1.0 - cos_psi**2)) < R_EARTH
            return 0.0 if behind else 1.0
        rho_e = math.asin(R_EARTH / a)
        rho_s = math.asin(R_SUN / AU)
        # separation between the Earth's centre (at −r) and the sun, seen from the satellite
        sep = math.acos(max(-1.0, min(1.0, -cos_psi)))
        visible = 1.0 - _disc_overlap(rho_s, rho_e, sep) / (math.pi * rho_s**2)
        return min(1.0, max(0.0, visible))  # rounding at the umbra edge must not give −1e-11

    def flux(self, t: float) -> float:
        """The sun flux on the spacecraft.

        Parameters
        ----------
        t : float
            Time, s (as for :meth:`illumination`).

        Returns
        -------
        float
            S = S0 × illumination, W/m².
        """
        return self.S0 * self.illumination(t)
