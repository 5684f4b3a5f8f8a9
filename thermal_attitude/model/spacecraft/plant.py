"""The stateful 3-axis plant: one model, the compiled step, the held inputs.

The same shape as the planar :class:`~thermal_attitude.model.planar.plant.Plant`:
``reset()``, ``t``, ``dt``, ``k``, ``step(n)``, ``outputs()``, ``peek(n)``,
``samples_ahead(n, count)``, plus setters for the 3-axis inputs, each held from
the next step on: the control torque u (B), the sun vector (in N, or in B when
``sun.frame`` is ``body``), the illumination ν ∈ [0, 1] and the flux S = ν S0.
Sim time is exactly ``k dt``.

Python is touched once per call, not per step: ``step(n)`` is one call of the
compiled step (:func:`.kernel.advance`), and the output columns of one sample
or of a whole burst are one call of :func:`.kernel.output_rows`.  With
finite-difference appendages the plant steps boundary by boundary
(:mod:`.thermal_fd`), so ``samples_ahead`` and ``peek`` go through ``step``
and ``outputs`` sample by sample (same results, no burst).
"""

from __future__ import annotations

import math
from collections.abc import Iterator

import numpy as np

from .batch import output_names
from .config import sun_direction
from .stepper import Stepper, build_model
from .thermal_fd import FDDrive

MAX_AHEAD = 4096
"""Most samples one :meth:`SpacecraftPlant.samples_ahead` call gives (it records each: about 1 kB a sample)."""


def _vector3(name: str, v) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (3,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{name} must be 3 finite numbers, got {v!r}")
    return a


class SpacecraftPlant:
    """Hub + appendages plant for a validated 3-axis parameter set (see :mod:`.config`).

    Parameters
    ----------
    params : dict
        Validated parameters (:func:`thermal_attitude.model.spacecraft.config.validate`).
    dt : float, optional
        Physics step, s (default ``sim.dt``).
    """

    def __init__(self, params: dict, dt: float | None = None):
        self.params = dict(params)
        self.model = build_model(self.params)
        self.dt = float(self.params["sim.dt"] if dt is None else dt)
        self.S0 = float(self.params["sun.S0"])
        self.body_frame = self.params["sun.frame"] == "body"
        self.stepper = Stepper(self.model, self.dt, self.S0, self.body_frame)
        self.names = tuple(self.params["appendages.names"])
        self.drive = FDDrive(self.model, self.params, self.dt) if FDDrive.needed(self.model) else None
        self._columns = ("t", *output_names(self.model))
        self._one = self._records(1)  # the current sample's record and columns, reused by every outputs() call
        self._one_out = np.empty((len(self._columns), 1))
        self._one_view = self._one_out[1:]
        self.reset()

    def reset(self) -> None:
        """Back to the initial attitude and rate, appendages at rest, ΔT = 0, dark, no torque, t = 0."""
        self.k = 0
        self.z = self.model.initial_state(self.params["initial.omega"])
        self.q = np.array(self.params["initial.quaternion"], dtype=float)
        self._nu = np.zeros(1)
        self._sun = np.array([sun_direction(self.params)], dtype=float)
        self._u = np.zeros((1, 3))
        if self.drive is not None:
            self.drive.reset()
            self.z[self.model.layout.dT] += self.drive.delta_T()
            self._plan()

    def _plan(self) -> None:
        """At a thermal boundary: the FD appendages' step with the held sun and flux, and their targets."""
        self._at_boundary = self.drive.snapshot()
        self._held = self.drive.plan(self.q, self._sun[0], self._nu[0] * self.S0, self.body_frame)

    def _replan(self) -> None:
        """A sun input set on a thermal boundary: redo the thermal step that starts there."""
        if self.drive is not None and self.k % self.drive.m == 0:
            self.drive.restore(self._at_boundary)
            self._plan()

    @property
    def t(self) -> float:
        """Sim time, s."""
        return self.k * self.dt

    @property
    def u(self) -> np.ndarray:
        """Held control torque, N m (B)."""
        return self._u[0].copy()

    @property
    def illumination(self) -> float:
        """Held illumination ν."""
        return float(self._nu[0])

    @property
    def sun_vector(self) -> np.ndarray:
        """Held unit sun vector, in N (or in B when ``sun.frame`` is ``body``)."""
        return self._sun[0].copy()

    def set_torque(self, u) -> None:
        """Hold the control torque u (3 finite numbers, N m, in B) from the next step on."""
        self._u[0] = _vector3("control torque", u)

    def set_sun_vector(self, s) -> None:
        """Hold the sun direction (3 finite numbers, not all zero; normalised), in N (in B if ``sun.frame`` is body)."""
        s = _vector3("sun vector", s)
        norm = float(np.linalg.norm(s))
        if norm == 0.0:
            raise ValueError("sun vector must not be zero")
        self._sun[0] = s / norm
        self._replan()

    def set_illumination(self, nu: float) -> None:
        """Hold the illumination factor ν ∈ [0, 1] (eclipse 0, full sun 1)."""
        nu = float(nu)
        if not (math.isfinite(nu) and 0.0 <= nu <= 1.0):
            raise ValueError(f"illumination must be in [0, 1], got {nu!r}")
        self._nu[0] = nu
        self._replan()

    def set_flux(self, S: float) -> None:
        """Hold the sun flux S = ν S0 (W/m², finite, ≥ 0; above S0 is allowed) from the next step on."""
        S = float(S)
        if not (math.isfinite(S) and S >= 0.0):
            raise ValueError(f"sun flux S must be finite and >= 0 W/m^2, got {S!r}")
        self._nu[0] = S / self.S0
        self._replan()

    def step(self, n: int = 1) -> None:
        """Advance n physics steps with the held inputs (the FD appendages' sun from their thermal step's start)."""
        if self.drive is None:
            self.stepper.advance(self.z, self.q, n, self._nu, self._sun, self._u)
            self.k += n
            return
        while n > 0:
            j = self.k % self.drive.m
            count = min(n, self.drive.m - j)
            self.stepper.advance(self.z, self.q, count, self._nu, self._sun, self._u, held=self._held_rows(j))
            self.k += count
            n -= count
            if self.k % self.drive.m == 0:
                self._plan()

    def _held_rows(self, j: int) -> tuple:
        targets, mask = self._held
        return targets[j:], mask

    def _records(self, rows: int) -> tuple:
        m = self.model
        return (np.empty((rows, m.n_state)), np.empty((rows, 4)), np.empty((rows, m.n_input)),
                np.empty((rows, len(m.appendages))))

    def _record(self) -> tuple:
        """(Z, Q, W, S) of the current sample, with the inputs that the next step holds (one row, reused)."""
        held = None if self.drive is None else self._held_rows(self.k % self.drive.m)
        self.stepper.advance(self.z, self.q, 0, self._nu, self._sun, self._u, self._one, held)  # no step: z, q kept
        return self._one

    def _columns_of(self, record: tuple, k: np.ndarray) -> np.ndarray:
        """(columns, K): t = k dt, then :meth:`.SpacecraftModel.sample` of the recorded samples."""
        out = np.empty((len(self._columns), len(k)))
        out[0] = k * self.dt
        self.model.sample(*record, out=out[1:])
        return out

    def outputs(self) -> dict[str, float]:
        """The output columns (see :func:`.batch.columns`) at the current time, as floats."""
        self.model.sample(*self._record(), out=self._one_view)
        self._one_out[0, 0] = self.k * self.dt
        return dict(zip(self._columns, self._one_out[:, 0].tolist(), strict=True))

    def max_ahead(self, n: int) -> int:
        """How many samples n steps apart :meth:`samples_ahead` gives at once: :data:`MAX_AHEAD` for any n ≥ 1."""
        return MAX_AHEAD if n >= 1 else 0

    def _ahead(self, n: int, count: int) -> tuple[int, int]:
        n, count = int(n), int(count)
        if n < 1 or not 0 <= count <= self.max_ahead(n):
            raise ValueError(f"samples ahead need n >= 1 steps apart and 0 <= count <= {MAX_AHEAD}, got {n}, {count}")
        return n, count

    def samples_ahead(self, n: int, count: int) -> Iterator[dict[str, float]]:
        """The outputs n, 2n, … count·n steps on with the held inputs, the plant standing at each as it is yielded.

        Parameters
        ----------
        n, count : int
            Steps between samples (≥ 1) and how many (≤ :meth:`max_ahead`); stop iterating to stay at the last
            sample yielded.  Set no input while iterating: the samples are computed with the inputs held at
            the first one.

        Returns
        -------
        Iterator[dict[str, float]]
            As :meth:`outputs`.  All count·n steps are one compiled call and all count samples' columns another,
            at the first ``next``; each sample is the state that ``step`` reaches, bit for bit.  With
            finite-difference appendages: ``step(n)`` then :meth:`outputs` per sample.
        """
        n, count = self._ahead(n, count)
        return self._stepped_ahead(n, count) if self.drive is not None else self._burst(n, count)

    def _stepped_ahead(self, n: int, count: int) -> Iterator[dict[str, float]]:
        for _ in range(count):
            self.step(n)
            yield self.outputs()

    def _burst(self, n: int, count: int) -> Iterator[dict[str, float]]:
        Z, Q, W, S = rec = self._records(count + 1)
        self.stepper.advance(self.z.copy(), self.q.copy(), n * count, self._nu, self._sun, self._u, rec, every=n)
        k0 = self.k
        rows = self._columns_of((Z[1:], Q[1:], W[1:], S[1:]), k0 + n * np.arange(1, count + 1)).T.tolist()
        for j, values in enumerate(rows, 1):
            self.z, self.q, self.k = Z[j], Q[j], k0 + j * n  # rows of this burst's own record
            yield dict(zip(self._columns, values, strict=True))

    def peek(self, n: int) -> dict[str, float]:
        """The outputs (as :meth:`outputs`) n steps on with the held inputs, the plant not moved.

        A later ``step(n)`` with the same inputs reaches the same state by the same arithmetic, bit for bit.
        Lag models: one compiled call from a copy of the state; finite-difference appendages: ``step(n)`` and
        :meth:`outputs`, then back to the state, the held targets and the FD temperatures before it.
        """
        n = int(n)
        if n < 0:
            raise ValueError(f"peek needs n >= 0 steps, got {n}")
        if n == 0:
            return self.outputs()
        if self.drive is not None:
            saved = (self.z.copy(), self.q.copy(), self.k, self._held, self._at_boundary, self.drive.snapshot())
            try:
                self.step(n)
                return self.outputs()
            finally:
                self.z, self.q, self.k, self._held, self._at_boundary = saved[:5]
                self.drive.restore(saved[5])
        Z, Q, W, S = rec = self._records(2)
        self.stepper.advance(self.z.copy(), self.q.copy(), n, self._nu, self._sun, self._u, rec, every=n)
        values = self._columns_of((Z[1:], Q[1:], W[1:], S[1:]), np.array([self.k + n]))[:, 0].tolist()
        return dict(zip(self._columns, values, strict=True))

    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(z, quaternion, held w) of the current sample (copies)."""
        Z, Q, W, _ = self._record()
        return Z[0].copy(), Q[0].copy(), W[0].copy()

    def shape(self, name: str, x) -> np.ndarray:
        """Deflection of appendage ``name`` at stations x (m from its root): (len(x), 3), m, in B."""
        return self.model.deflection(self.z, self.model.index(name), x)

    def tip(self, name: str) -> np.ndarray:
        """Tip deflection of appendage ``name``, m, in B."""
        i = self.model.index(name)
        return self.model.deflection(self.z, i, [self.model.appendages[i].app.L])[0]
