"""The 3-axis plant as the runtime steps it: :class:`SpacecraftPlant` with the shared sun inputs.

Its setters: those of :class:`~.sunlit.Sunlit` (``set_sun_flux``,
``set_illumination``, ``set_eclipse``, ``set_sunlight``; the flux in use is
ν S0), ``set_torque(u)`` (3 components, N m, in B, or a
:class:`ReferenceTorque` in N, rotated into B with the attitude at the step
boundary where it is applied) and ``set_sun_vector(s)`` (towards the sun, in
N, or in B when the config fixes the sun there).

**The config's sun schedule.**  From t = 0 (and after every reset) the
illumination follows the ``sun.*`` history of the parameter set, exactly as
the batch :func:`~thermal_attitude.model.spacecraft.simulate` does: ν(t_k)
held over step k.  The first ``sun_flux`` or ``illumination`` input (or the
``~/set_sunlight`` service) ends it: from then on the flux is the input's.
A ``sun_vector`` input replaces the direction (``sun.direction``, or the
orbit's sun in ``sun.mode: orbit``) and leaves the flux schedule running;
``eclipse`` holds the flux at 0 whatever its source.

``outputs``, ``peek`` and ``samples_ahead`` are :class:`~.sunlit.Sunlit`'s,
over the engine's (:meth:`SpacecraftPlant.samples_ahead`), with the sun
direction in use, in B, as ``sun_x``, ``sun_y``, ``sun_z``, and ω̇ and the thermal
moments (:class:`~thermal_attitude.model.spacecraft.batch.DerivedColumns`).
"""

from __future__ import annotations

import math

import numpy as np

from ..model.planar.presets import flux_history
from ..model.spacecraft.batch import DerivedColumns
from ..model.spacecraft.config import ReferenceTorque
from ..model.spacecraft.incidence import dcm
from ..model.spacecraft.plant import SpacecraftPlant
from .sunlit import Sunlit

MODE_KEYS = ("L", "rhoA", "EI", "m_tip", "N_modes", "kind")
"""An appendage's keys that fix its mode shapes: where they are unchanged by a rebuild, its modal state carries over."""
LAYOUT_KEYS = ("N_modes", "kind")
"""An appendage's keys that fix the state's layout: a run-time change of one cannot carry the state over."""


def check_carry(old: dict, new: dict) -> None:
    """ValueError, with the reason, for a run-time change whose state cannot be carried over to the rebuilt model.

    That is another number of modes or another kind (the state has another size), or finite-difference appendages
    (their temperature field is not part of the state the rebuild maps).
    """
    for name in new["appendages.names"]:
        for key in LAYOUT_KEYS:
            k = f"appendages.{name}.{key}"
            if old[k] != new[k]:
                raise ValueError(f"parameter {k!r}: {old[k]!r} -> {new[k]!r} changes the state's size, so the state "
                                 "cannot be carried over at run time; set it in the parameter file and restart")
    fd = [n for n in new["appendages.names"] if new[f"appendages.{n}.thermal.model"].endswith("_fd")]
    if fd:
        raise ValueError(f"appendage(s) {', '.join(fd)} use a finite-difference thermal model, whose temperature field "
                         "a rebuild cannot carry over; set physics parameters in the parameter file and restart")


TIP_FRACTION = 0.1
"""The model is linear in the deflection: beyond |tip| = TIP_FRACTION L of an appendage it is out of its range."""
RATE_FRACTION = 0.1
"""The small-rate assumption (no centrifugal stiffening, whose relative size is (|ω|/ω_1)²): |ω| ≤ RATE_FRACTION ω_1,
ω_1 = 2π f_1 the lowest coupled flexible frequency."""
STEP_FRACTION = 1.0
"""The rotation split samples the fastest mode: ω_max dt ≤ STEP_FRACTION (at least 2π steps per period of the
fastest coupled mode, ω_max = 2π f_max); a coarser step is warned of."""


def _to_body(w: float, x: float, y: float, z: float, v: list) -> tuple[float, float, float]:
    """v (in N) in B for the attitude q = (w, x, y, z) of B relative to N: v rotated by q*, in plain floats
    (v' = v + w t − u × t with t = −2 u × v, u = (x, y, z))."""
    tx, ty, tz = -2.0 * (y * v[2] - z * v[1]), -2.0 * (z * v[0] - x * v[2]), -2.0 * (x * v[1] - y * v[0])
    return (v[0] + w * tx - (y * tz - z * ty), v[1] + w * ty - (z * tx - x * tz), v[2] + w * tz - (x * ty - y * tx))


def _carry_slope_lags(old_model, new_model, i: int, same_modes: bool, z_old: np.ndarray, z: np.ndarray) -> None:
    """Appendage i's slope-feedback lag states (:mod:`~thermal_attitude.model.spacecraft.slope`) from z_old into z.

    Where slope feedback is on in both models: every lag state if the modes are unchanged; otherwise the quasistatic
    slope's (the coefficient of x, whatever the modes), the modal ones starting at rest as the modes do.  Where it is
    switched on, its states start at rest.
    """
    sa, sb = old_model.slope, new_model.slope
    if sa.e0[i] < 0 or sb.e0[i] < 0:
        return
    n = sb.per_dir[i] * sb.n_dir[i]
    block = z_old[old_model.layout.e][sa.e0[i]:sa.e0[i] + n]
    if not same_modes:
        block = np.where(np.arange(n) % sb.per_dir[i] == sb.per_dir[i] - 1, block, 0.0)
    z[new_model.layout.e][sb.e0[i]:sb.e0[i] + n] = block


class SpacecraftRuntimePlant(Sunlit):
    """A :class:`SpacecraftPlant` with flux, illumination, eclipse, torque and sun-direction inputs."""

    RESET_STATE = ("the initial.* attitude and rate, appendages at rest, Delta T = 0, the sun as the config's"
                   " schedule gives it")

    def __init__(self, plant: SpacecraftPlant):
        f = plant.model.system_frequencies
        self._omega_1 = 2.0 * np.pi * float(f[0]) if f.size else math.inf
        self._lengths = {name: plant.model.appendages[plant.model.index(name)].app.L for name in plant.names}
        self._derived = DerivedColumns(plant.model)
        self.range_notes: dict[str, str] = {}
        """Where the run has left the model's range: key → one line, the first time (read by the node)."""
        omega_max = 2.0 * np.pi * float(f[-1]) if f.size else 0.0
        if omega_max * plant.dt > STEP_FRACTION:
            self.range_notes["step"] = (
                f"sim.dt = {plant.dt:g} s is coarse for the fastest coupled mode ({f[-1]:.4g} Hz): omega_max dt ="
                f" {omega_max * plant.dt:.3g} > {STEP_FRACTION:g}; the rotation split is not accurate there"
                f" (use sim.dt <= {STEP_FRACTION / omega_max:.3g} s)")
        super().__init__(plant, plant.S0)

    @property
    def plant(self) -> SpacecraftPlant:
        """The 3-axis engine."""
        return self.engine

    @property
    def names(self) -> tuple[str, ...]:
        """The appendages, in order."""
        return self.engine.names

    def _history_of(self, params: dict):
        """ν(t), the batch run's (its flux history with S0 = 1)."""
        return flux_history({**params, "thermal.S0": 1.0})

    def _scheduled_source(self, value: float) -> float:
        return value * self.S0

    def _engine_ahead(self, n: int) -> int:
        return self.engine.max_ahead(n)

    def _update_flux(self) -> None:
        """The engine's illumination: 0 in eclipse, the schedule's ν itself (as the batch run holds it), or S/S0."""
        S = 0.0 if self.eclipse else self.S_src
        if self.eclipse or self.scheduled:
            nu = 0.0 if self.eclipse else self._sched
            if nu != self.engine.illumination:
                self.engine.set_illumination(nu)
        elif S != self.S or S / self.S0 != self.engine.illumination:
            self.engine.set_flux(S)
        if S != self.S:
            self.S, self.t_S = S, self.t

    def _in_sim_time(self, out: dict, t0: float, S: float, t_S: float) -> dict:
        out = super()._in_sim_time(out, t0, S, t_S)
        s = self.engine._sun[0].tolist()  # noqa: SLF001 - the held sun, without the property's copy
        if not self.engine.body_frame:
            s = _to_body(out["qw"], out["qx"], out["qy"], out["qz"], s)
        out["sun_x"], out["sun_y"], out["sun_z"] = s
        out.update(self._derived(out))
        self._check_range(out)
        return out

    def _check_range(self, out: dict) -> None:
        """Note (once each) a tip deflection beyond TIP_FRACTION L and a rate beyond the small-rate bound."""
        notes = self.range_notes
        rate = math.sqrt(out["wx"] ** 2 + out["wy"] ** 2 + out["wz"] ** 2)
        if rate > RATE_FRACTION * self._omega_1 and "rate" not in notes:
            notes["rate"] = (f"|omega| = {rate:.4g} rad/s at t = {out['t']:.9g} s exceeds {RATE_FRACTION:g} x the"
                             f" lowest flexible frequency ({self._omega_1:.4g} rad/s): outside the small-rate model")
        for name, L in self._lengths.items():
            tip = math.sqrt(out[f"{name}.tip_x"] ** 2 + out[f"{name}.tip_y"] ** 2 + out[f"{name}.tip_z"] ** 2)
            if tip > TIP_FRACTION * L and f"tip/{name}" not in notes:
                notes[f"tip/{name}"] = (f"{name}: tip deflection {tip:.4g} m at t = {out['t']:.9g} s exceeds"
                                        f" {TIP_FRACTION:g} L = {TIP_FRACTION * L:.4g} m: outside the model, which is"
                                        " linear in the deflection")

    # --- reconfiguration -------------------------------------------------------------------------------------------

    def configure(self, values: dict) -> None:
        """A parameter set that needs no rebuild: ``initial.*`` (what :meth:`reset` restores) and the sun schedule."""
        for key in ("initial.omega", "initial.quaternion"):
            self.engine.params[key] = values[key]
        super().configure(values)

    def take_state(self, old: SpacecraftRuntimePlant) -> None:
        """Carry the state of ``old`` (another model, the same layout: :func:`check_carry`) over to this one.

        The attitude, the body rate ω and every ΔT are kept; so are each appendage's modal coordinates and rates
        where its modes are unchanged (:data:`MODE_KEYS`), otherwise it starts at rest in B.  The momenta follow
        from the new model, P = 𝕄 V − 𝔾 Ṁ_T (with the same inertia and modes: the same H and P_q).  Call it after
        the held inputs are set, at the instant the new model takes over.
        """
        a, b = old.engine, self.engine
        z_old, q_old, w_old = a.state()
        V_old, _ = a.model.velocities(z_old, w_old)
        la, lb = a.model.layout, b.model.layout
        z, V = np.zeros(lb.n_state), np.zeros(lb.n_v)
        z[lb.dT], V[:3] = z_old[la.dT], V_old[:3]
        for i, name in enumerate(b.names):
            same_modes = all(a.params[f"appendages.{name}.{key}"] == b.params[f"appendages.{name}.{key}"]
                             for key in MODE_KEYS)
            if same_modes:
                for d in range(lb.dirs[i].start, lb.dirs[i].stop):
                    modes = lb.modes[d]
                    z[lb.q][modes] = z_old[la.q][la.modes[d]]
                    V[3:][modes] = V_old[3:][la.modes[d]]
            _carry_slope_lags(a.model, b.model, i, same_modes, z_old, z)
        b.q = q_old.copy()
        b.z = z
        w = b.state()[2]  # the new model's held inputs (ΔT targets) at this state
        V_rest, _ = b.model.velocities(z, w)  # V with P = 0: what ΔT and w alone give
        z[: lb.n_v] = b.model.M @ (V - V_rest)

    # --- torque and sun direction -------------------------------------------------------------------------------------

    def set_torque(self, u) -> None:
        """Control torque u (3 components, N m, in B), or a :class:`ReferenceTorque` rotated into B now."""
        if isinstance(u, ReferenceTorque):
            u = dcm(self.engine.q).T @ np.asarray(u.u_N, dtype=float)
        self.engine.set_torque(u)

    def set_sun_vector(self, s) -> None:
        """Direction towards the sun (normalised), in N."""
        self.engine.set_sun_vector(s)

    @property
    def torque(self) -> np.ndarray:
        """The torque in use, N m (B)."""
        return self.engine.u
