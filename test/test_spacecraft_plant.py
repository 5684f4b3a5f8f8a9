"""The stepping 3-axis plant: same trajectory as the batch run, held inputs, setters, resets, shapes."""

import math

import numpy as np
import pytest

from thermal_attitude.model.spacecraft import SpacecraftPlant, config, simulate


@pytest.fixture(scope="module")
def params():
    _, p = config.load_yaml("config/wings_and_boom.yaml")
    return config.validate({"initial.omega": [0.002, -0.001, 0.003], "sim.dt": 0.02}, base=p)


def test_stepping_reproduces_the_batch_run_with_changing_inputs(params):
    """Torque and illumination changed between steps, the sun vector turned: stepping == batch.

    The same compiled step runs both; the outputs differ only by the rounding of one-row against many-row
    matrix products (and the plant's renormalisation of the sun vector).
    """
    dt, K = 0.02, 500
    t = np.arange(K + 1) * dt
    nu = np.where(t < 3.0, 0.0, np.where(t < 7.0, 1.0, 0.4))
    torque = np.column_stack((0.1 * np.sin(t), 0.05 * np.ones_like(t), -0.2 * (t > 5.0)))
    ang = 0.05 * t
    sun = np.column_stack((np.cos(ang) * 0.6, np.sin(ang) * 0.6, np.full_like(t, 0.8)))
    batch = simulate(params, duration=K * dt, illumination=lambda _t: nu, torque=lambda _t: torque,
                     sun=lambda _t: sun)
    plant = SpacecraftPlant(params)
    rows = []
    for k in range(K + 1):
        plant.set_illumination(nu[k])
        plant.set_torque(torque[k])
        plant.set_sun_vector(sun[k])
        rows.append(plant.outputs())
        plant.step()
    for name in rows[0]:  # every column the plant reports (the batch adds the station deflections)
        stepped = np.array([r[name] for r in rows])
        scale = max(np.max(np.abs(batch[name])), 1e-300)
        assert np.max(np.abs(stepped - batch[name])) <= 1e-12 * scale, name
    assert plant.k == K + 1 and plant.t == pytest.approx((K + 1) * dt)
    assert np.max(np.abs(batch["mag_boom.dT_2"])) > 0.0 and np.max(np.abs(batch["ux"])) > 0.0


def test_flux_and_illumination_setters(params):
    plant = SpacecraftPlant(params)
    plant.set_flux(1367.0 * 0.25)
    assert plant.illumination == pytest.approx(0.25)
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="flux"):
            plant.set_flux(bad)
    for bad in (-0.1, 1.5, math.nan):
        with pytest.raises(ValueError, match="illumination"):
            plant.set_illumination(bad)
    for bad in ([0.0, 0.0, 0.0], [1.0, math.nan, 0.0], [1.0, 0.0]):
        with pytest.raises(ValueError, match="sun vector"):
            plant.set_sun_vector(bad)
    with pytest.raises(ValueError, match="control torque"):
        plant.set_torque([0.0, math.inf, 0.0])
    assert plant.illumination == pytest.approx(0.25)  # rejected inputs leave the held ones alone
    plant.set_sun_vector([0.0, 0.0, 3.0])
    assert np.array_equal(plant.sun_vector, [0.0, 0.0, 1.0])


def test_reset_and_shape(params):
    plant = SpacecraftPlant(params)
    plant.set_illumination(1.0)
    plant.step(200)
    first = plant.outputs()
    x = np.linspace(0.0, 7.5, 6)
    shape = plant.shape("wing_pos", x)
    assert shape.shape == (6, 3) and np.allclose(shape[0], 0.0, rtol=0, atol=1e-15)  # clamped root
    assert np.allclose(shape[-1], plant.tip("wing_pos"), rtol=0, atol=1e-15)
    assert np.allclose(plant.tip("wing_pos"), [first[f"wing_pos.tip_{c}"] for c in "xyz"], rtol=0, atol=1e-15)
    n = np.array(params["appendages.wing_pos.normal"])
    assert np.allclose(np.cross(shape, n), 0.0, atol=1e-15)  # a panel deflects along its normal only
    plant.reset()
    assert plant.k == 0 and plant.illumination == 0.0
    again = plant.outputs()
    assert again["wx"] == pytest.approx(params["initial.omega"][0], rel=1e-12) and again["wing_pos.dT"] == 0.0
    with pytest.raises(KeyError, match="no appendage named 'nope'"):
        plant.shape("nope", x)


def independent_outputs(plant: SpacecraftPlant) -> dict:
    """The output columns from the plant's state (z, q, w) by the equations of motion, written out here.

    V = 𝕄⁻¹(P + 𝔾Ṁ_T) with Ṁ_T = (c_M/τ)(ΔT_target − ΔT); V̇ = 𝕄⁻¹(Ṗ + 𝔾M̈_T) with Ḣ = u − ω × H,
    Ṗ_q = −C q̇ − K q + 𝔻 Ṁ_T + Q_e (the slope feedback's modal load, docs/flutter.md) and M̈_T = −Ṁ_T/τ;
    T = J_sc ω̇ + ω × J_sc ω − u; H_N rotated by scipy's Rotation;
    per appendage the tip Σ_d b_d (Σ_n φ_n(L) q_n − c_M ΔT_d L²/(2EI)), h = J_k ω + Σ D_n q̇_n − Σ G_d Ṁ_T,d and
    the incident flux from the sun in B (panel |n·s_B|, boom |s_⊥|).
    """
    from scipy.spatial.transform import Rotation

    m, (z, quat, w) = plant.model, plant.state()
    lay = m.layout
    nv, nd = lay.n_v, lay.n_dir
    H, X, dT, target, u = z[:3], z[lay.q], z[lay.dT], w[:nd], w[nd : nd + 3]
    MT_dot = m.c_M / m.tau * (target - dT)
    V = np.linalg.solve(m.M, z[:nv] + m.G @ MT_dot)
    omega = V[:3]
    P_dot = -m.C @ V - m.K[:, 3:] @ X + m.D_damp @ MT_dot
    P_dot[3:] += m.slope.load @ z[lay.e]
    P_dot[:3] = u - np.cross(omega, H)
    omega_dot = np.linalg.solve(m.M, P_dot + m.G @ (-MT_dot / m.tau))[:3]
    rot = Rotation.from_quat([*quat[1:], quat[0]])  # scalar last
    T = m.J_sc @ omega_dot + np.cross(omega, m.J_sc @ omega) - u
    s_B = rot.inv().apply(plant.sun_vector)
    out = {"t": plant.t, **dict(zip(("qw", "qx", "qy", "qz"), quat, strict=True))}
    for key, v in (("w", omega), ("T", T), ("u", u), ("H", rot.apply(H))):
        out.update({f"{key}{c}": v[i] for i, c in enumerate("xyz")})
    for i, geo in enumerate(m.appendages):
        name, L = geo.name, geo.app.L
        tip, h = np.zeros(3), geo.inertia() @ omega
        for j, d in enumerate(range(lay.dirs[i].start, lay.dirs[i].stop)):
            modes = lay.modes[d]
            v_tip = geo.modes.phi([L])[:, 0] @ X[modes] - m.c_M[d] * dT[d] * L**2 / (2.0 * geo.app.EI)
            tip += geo.directions[j] * v_tip
            h += geo.coupling()[j].T @ V[3 + modes.start : 3 + modes.stop] - geo.qs_coupling()[j] * MT_dot[d]
        out.update({f"{name}.tip_{c}": tip[k] for k, c in enumerate("xyz")})
        if geo.n_dir == 1:
            out[f"{name}.dT"] = dT[lay.dirs[i]][0]
            seen = abs(geo.directions[0] @ s_B)
        else:
            out[f"{name}.dT_1"], out[f"{name}.dT_2"] = dT[lay.dirs[i]]
            seen = np.linalg.norm(s_B - (geo.axis @ s_B) * geo.axis)
        out[f"{name}.S"] = plant.illumination * plant.S0 * seen
        out.update({f"{name}.h{c}": h[k] for k, c in enumerate("xyz")})
    return out


def test_output_columns_equal_the_equations_written_out(params):
    """Every column of outputs() and of a burst of samples_ahead, on a tumbling wings-and-boom spacecraft with
    the sun turning through it, a torque and partial sun: the compiled output pass == the equations to 1e-12."""
    plant = SpacecraftPlant(params)
    plant.set_sun_vector([0.6, 0.0, 0.8])
    plant.set_illumination(0.8)
    plant.set_torque([0.05, -0.02, 0.1])
    plant.step(150)
    samples = [(plant.outputs(), independent_outputs(plant))]
    samples += [(out, independent_outputs(plant)) for out in plant.samples_ahead(40, 6)]
    assert list(samples[0][0]) == list(samples[0][1])  # the same columns, in the same order
    zero = []
    for name in samples[0][0]:
        ours, ref = (np.array([s[i][name] for s in samples]) for i in (0, 1))
        scale = np.max(np.abs(ref))
        assert np.max(np.abs(ours - ref)) <= 1e-12 * scale, name
        zero += [name] if scale == 0.0 else []
    # an appendage along its axis a (wings ±B2, boom −B1) neither deflects nor carries momentum along a
    assert zero == ["wing_pos.tip_y", "wing_pos.hy", "wing_neg.tip_y", "wing_neg.hy", "mag_boom.tip_x", "mag_boom.hx"]
