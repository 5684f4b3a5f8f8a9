"""The planar plant as the runtime steps it: the model's :class:`Plant` with the shared sun inputs.

Its setters: those of :class:`~.sunlit.Sunlit` (``set_sun_flux``,
``set_illumination``, ``set_eclipse``, ``set_sunlight``) and
``set_torque(u)``, the external hub torque about B3, N m.
``outputs()["t_S"]`` is the sim time at which the flux in use took its value.

**The config's sun schedule.**  From t = 0 (and after every reset) the flux
follows the ``sun.*`` history of the parameter set, S(t_k) held over step k,
exactly as the batch :func:`~thermal_attitude.model.planar.simulate.simulate`
does (the same :func:`~thermal_attitude.model.planar.presets.flux_history`
evaluated at the same times), until a ``sun_flux`` or ``illumination`` input
or ``set_sunlight`` replaces it (:mod:`.sunlit`).

**A rebuild carries the state over** (:meth:`PlanarPlant.take_state`): θ, θ̇
and ΔT are kept, and so are the modal coordinates and rates where the modes
are unchanged (:data:`MODE_KEYS`); where they change, the appendage restarts
at its quasistatic shape (q = 0, q̇ = 0).  The momenta follow from the new
model.  :func:`check_carry` refuses a change that cannot carry the state.
"""

from __future__ import annotations

import numpy as np

from ..model.planar.plant import Plant
from ..model.planar.presets import flux_history
from .sunlit import Sunlit

MODE_KEYS = ("appendage.L", "appendage.rhoA", "appendage.EI", "appendage.m_tip", "appendage.N_modes")
"""The keys that fix the mode shapes: where they are unchanged by a rebuild, the modal state carries over."""


def check_carry(old: dict, new: dict) -> None:
    """ValueError, with the reason, for a run-time change whose state cannot be carried over to the rebuilt model.

    That is another number of modes (the state has another size) or a finite-difference thermal model (its
    temperature field is not part of the state the rebuild maps).
    """
    key = "appendage.N_modes"
    if old[key] != new[key]:
        raise ValueError(f"parameter {key!r}: {old[key]!r} -> {new[key]!r} changes the state's size, so the state "
                         "cannot be carried over at run time; set it in the parameter file and restart")
    if new["thermal.model"].endswith("_fd"):
        raise ValueError(f"thermal.model {new['thermal.model']!r} is a finite-difference model, whose temperature "
                         "field a rebuild cannot carry over; set physics parameters in the parameter file and restart")


class PlanarPlant(Sunlit):
    """A :class:`Plant` with the config's sun schedule, source flux, illumination, eclipse and torque inputs."""

    RESET_STATE = "rest state (theta = 0, appendage at rest, Delta T = 0), the sun as the config's schedule gives it"

    def __init__(self, plant: Plant):
        super().__init__(plant, plant.params["thermal.S0"])

    @property
    def plant(self) -> Plant:
        """The planar engine."""
        return self.engine

    def _history_of(self, params: dict):
        """S(t), W/m²: the batch run's flux history."""
        return flux_history(params)

    def _engine_ahead(self, n: int) -> int:
        return self.plant.max_ahead // n

    def set_torque(self, u: float) -> None:
        """External hub torque u, N m."""
        self.engine.set_torque(u)

    @property
    def torque(self) -> float:
        """The torque in use, N m."""
        return self.engine.u

    def take_state(self, old: PlanarPlant) -> None:
        """Carry the state of ``old`` (another model, the same N_modes: :func:`check_carry`) over to this one.

        θ, θ̇ and ΔT are kept; so are the modal coordinates q and rates q̇ where the modes are unchanged
        (:data:`MODE_KEYS`), otherwise the appendage restarts at its quasistatic shape v_qs under the current
        M_T (q = 0) at rest in B (q̇ = 0).  The momenta follow from the new model, P = M Ẋ − G Ṁ_T (with the same
        mass matrix, modes and Ṁ_T, a change of ``zeta`` or ``damping``: the same P, so the same H; another τ or
        c_M moves Ṁ_T at the same ΔT, and H by −g ΔṀ_T).  Call it after the held inputs are set, at the instant
        the new model takes over.
        """
        a, b = old.plant, self.plant
        n = a.model.n_dof
        X, X_dot = np.zeros(n), np.zeros(n)
        rates = a.rates()
        X[0], X_dot[0] = a.z[0], rates[0]
        if all(a.params[key] == b.params[key] for key in MODE_KEYS):
            X[1:], X_dot[1:] = a.z[1:n], rates[1:]
        b.set_state(X, X_dot, a.z[2 * n])


def publish_every(values: dict) -> int:
    """Physics steps per telemetry sample, 1/(node.publish_rate sim.dt); ValueError unless a whole number ≥ 1."""
    rate, dt = values["node.publish_rate"], values["sim.dt"]
    ratio = 1.0 / (rate * dt)
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * ratio:
        raise ValueError(
            f"node.publish_rate = {rate:g} Hz with sim.dt = {dt:g} s gives {ratio:.6g} steps per sample;"
            " 1/(publish_rate * dt) must be a whole number >= 1"
        )
    return n


def build_plant(values: dict) -> PlanarPlant:
    """The plant for a validated set; ValueError if it cannot be built or its propagator is not finite."""
    try:
        plant = Plant(values)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
        raise ValueError(f"cannot build the model: {exc}") from None
    if not (np.all(np.isfinite(plant.propagator.Phi)) and np.all(np.isfinite(plant.propagator.Gamma))):
        raise ValueError("cannot build the model: the discrete propagator is not finite for these parameters")
    return PlanarPlant(plant)


def model_summary(plant: PlanarPlant) -> str:
    """I_sc (Eq 9) and the coupled and fixed-base fundamental frequencies, for sizing gains."""
    m = plant.plant.model
    return (f"I_sc = {m.I_sc:.6g} kg m^2, coupled (free hub) frequency {m.f_system:.6g} Hz,"
            f" fixed-base frequency {m.f_fixed_base:.6g} Hz, tau = {m.tau:.6g} s")
