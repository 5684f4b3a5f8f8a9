"""Thermal flutter in the 3-axis engine and ``thermal-attitude stability`` (docs/flutter.md).

Conventions: θ0 is the angle from the appendage's root→tip axis a to the direction towards the sun s (cos θ0 = s·a),
measured towards the first bending direction b_1 (s = cos θ0 a + sin θ0 b_1, fixed in B).  θ0 = 135°: the tip
points 45° away from the sun; θ0 = 45°: 45° towards it.  Every check uses ζ = 0 or states the damping reading
(``damping: modal``, the default, unless it says ``distributed``); ζ_cr and ``zeta_modal`` are modal damping ratios.
"""

import json
import math

import numpy as np
import pytest
from cli_util import run_here, run_process
from flutter_reference import FlutterFE, critical_zeta, cubic_roots, envelope_rate, tube_constants

from thermal_attitude.model.linear import linearize_spacecraft
from thermal_attitude.model.spacecraft import SpacecraftPlant, config, simulate
from thermal_attitude.model.spacecraft.stepper import Stepper, build_model
from thermal_attitude.studies import stability

STIFF = [1e9, 0.0, 0.0, 0.0, 1e9, 0.0, 0.0, 0.0, 1e9]
TUBE = dict(R_tube=0.00953, h_wall=0.000203, rho=8026.0, c=502.0, k=16.6, absorptivity=0.3, alpha_cte=1.69e-5,
            EI=84.0)


def boom(theta0, **values):
    """The paper's boom on the boom_3axis hub with the sun fixed in B at θ0, ζ = 0 unless given."""
    _, p = config.load_yaml("config/boom_3axis.yaml")
    th = math.radians(theta0)
    base = {"sun.direction": [math.cos(th), math.sin(th), 0.0], "appendages.boom.zeta": 0.0}
    return config.validate({**base, **values}, base=p)


def fe_boom(theta0, I_hub, zeta=0.0, damping="modal", n_el=40):
    """The independent FE reference for the paper's boom rooted at 1 m on a hub of inertia I_hub about B3."""
    c_M, dTdS, tau = tube_constants(**TUBE)
    return FlutterFE.build(I_hub=I_hub, R_sc=1.0, L=7.5, rhoA=0.087, EI=84.0, m_tip=1.5, c_M=c_M, tau=tau,
                           kappa=math.cos(math.radians(theta0)) * dTdS * 1367.0, zeta=zeta, damping=damping,
                           n_el=n_el)


@pytest.fixture(scope="module")
def fe_135():
    """The FE reference at θ0 = 135° on the boom_3axis hub (J_zz = 1250 kg m²), ζ = 0.001 under both readings:
    the first mode's eigenvalue, and ζ_cr (the modal ζ at which its real part is zero, by root finding)."""
    return {"modal": fe_boom(135.0, 1250.0, 0.001).oscillatory()[0],
            "distributed": fe_boom(135.0, 1250.0, 0.001, "distributed").oscillatory()[0],
            "zeta_cr": critical_zeta(lambda z: fe_boom(135.0, 1250.0, z)),
            "beam_share": fe_boom(135.0, 1250.0).beam_share()[0]}


def first_mode(res, direction=1):
    return next(m for m in res["modes"] if m["direction"] == direction and m["verdict"] != "divergence")


def tip_oscillation(p, duration, dt=0.05):
    """t and the b_1 tip deflection about the linear export's equilibrium, from a sunrise at t = 0."""
    out = simulate(p, duration=duration, dt=dt)
    lin = linearize_spacecraft(p)
    return out["t"], out["boom.tip_y"] - lin.y_op[lin.outputs.index("boom.tip_y")], out


@pytest.mark.slow
@pytest.mark.parametrize("theta0", [135.0, 45.0])
def test_time_domain_envelope_follows_the_reported_growth_rate(theta0):
    """Stiff hub, ζ = 0: after a sunrise the tip oscillates about the export's equilibrium and its envelope grows
    (away from the sun) or decays (towards it) at the real part that ``stability`` reports (the issue asks 2%;
    measured 6e-6 and 7e-5, checked to 1e-3)."""
    p = boom(theta0, **{"hub.J_hub": STIFF})
    rate = first_mode(stability.analyse(p))["growth_rate"]
    t, y, _ = tip_oscillation(p, 3000.0)
    late = t > 300.0  # the uniform lag has settled (τ = 22 s)
    measured = envelope_rate(t[late], y[late])
    assert measured == pytest.approx(rate, rel=1e-3)
    assert (rate > 0) == (theta0 > 90.0) and abs(rate) > 3e-4


@pytest.mark.slow
@pytest.mark.parametrize("damping", ["modal", "distributed"])
def test_time_domain_at_the_configured_damping_on_the_free_hub(damping, fe_135):
    """boom_3axis as shipped (ζ = 0.001, free hub) with the sun at 135°: under the modal reading the first mode
    decays at the FE reference's −2.27e-4 1/s; under the distributed one (mode 1 damped at 0.093ζ) it grows at the
    FE's +3.7e-4 1/s.  The envelope of a 4000 s run after a sunrise against the FE eigenvalue: measured 2e-6 apart
    under both readings, checked to 1e-4."""
    p = boom(135.0, **{"appendages.boom.zeta": 0.001, "appendages.boom.damping": damping})
    t, y, _ = tip_oscillation(p, 4000.0)
    late = t > 300.0
    expected = fe_135[damping].real
    assert envelope_rate(t[late], y[late]) == pytest.approx(expected, rel=1e-4)
    assert (expected > 0) == (damping == "distributed")


def test_slope_feedback_false_is_todays_model():
    """slope_feedback: false adds no states and gives no growth: the undamped mode neither grows nor decays."""
    p = boom(135.0, **{"hub.J_hub": STIFF, "appendages.boom.thermal.slope_feedback": False})
    assert build_model(p).layout.n_e == 0
    t, y, _ = tip_oscillation(p, 3000.0)
    assert abs(envelope_rate(t[t > 300.0], y[t > 300.0])) < 3e-6


@pytest.mark.parametrize("J_hub", [STIFF, None])
def test_independent_fe_model_agrees_with_the_growth_rate(J_hub):
    """The FE beam of test/flutter_reference.py (40 Hermite elements, δT lagged at every Gauss point, the hub
    turning about B3 with J_zz) against the engine's analysis, ζ = 0: the growth rates of the first three modes
    bending in the sun's plane, for the stiff hub and the boom_3axis hub.  The issue asks 2%; measured ≤ 7.4e-6
    (the third mode on the boom_3axis hub, the FE's discretisation), so the check is 1e-5 (keeping only the
    diagonal of the modal coupling ∫φ_n''φ_k' dx misses it by 6e-5 to 7e-4)."""
    p = boom(135.0, **({"hub.J_hub": J_hub} if J_hub else {}))
    mine = [m for m in stability.analyse(p)["modes"] if m["direction"] == 1][:3]
    c_M, dTdS, tau = tube_constants(**TUBE)
    fe = FlutterFE.build(I_hub=np.reshape(p["hub.J_hub"], (3, 3))[2, 2], R_sc=1.0, L=7.5, rhoA=0.087, EI=84.0,
                         m_tip=1.5, c_M=c_M, tau=tau, kappa=math.cos(math.radians(135.0)) * dTdS * 1367.0)
    lam = fe.oscillatory()[:3]
    assert [m["growth_rate"] for m in mine] == pytest.approx(lam.real, rel=1e-5)
    assert [m["f_hz"] for m in mine] == pytest.approx(np.abs(lam) / (2 * math.pi), rel=1e-6)
    assert all(m["verdict"] == "flutter" for m in mine)


def test_paper_boom_at_135_deg_is_stable_under_the_modal_reading(fe_135):
    """The issue's case: the paper's boom on the boom_3axis hub, sun fixed in B at 135°, ζ = 0.001 (modal, the
    default).  The first mode is stable with the FE reference's real part (−2.27e-4 1/s; the FE damps each
    fixed-base mode at ζ; measured gap 1.7e-6) and ζ_cr is the FE's root of Re λ(ζ) = 0 (6.56e-4; measured gap
    9e-7), in the units the user types: zeta_modal is the configured 0.001."""
    p = boom(135.0, **{"appendages.boom.zeta": 0.001})
    assert p["appendages.boom.damping"] == "modal"
    m = first_mode(stability.analyse(p))
    assert m["verdict"] == "stable"
    assert m["growth_rate"] == pytest.approx(fe_135["modal"].real, rel=1e-5)
    assert -2.4e-4 < m["growth_rate"] < -2.2e-4  # the issue: "only −2.3e-4 1/s"
    assert m["zeta_cr"] == pytest.approx(fe_135["zeta_cr"], rel=1e-5)
    assert 6e-4 < m["zeta_cr"] < 7.5e-4  # the issue: "below about 7e-4"
    assert m["zeta_modal"] == pytest.approx(0.001, rel=1e-9)


def test_distributed_reading_flutters_with_the_same_modal_zeta_cr(fe_135):
    """The same case under ``damping: distributed`` (c = 2ζωρA on the beam only): the first mode is damped at
    ζ times the beam's share of its modal mass (the FE's Φᵀ M_beam Φ, 0.0935), below ζ_cr, and flutters at the
    FE reference's growth rate (same reading in the FE; measured gap 1e-6).  ζ_cr, a modal ratio, does not depend
    on the reading; zeta_modal is 3e-7 from 0.001 times the FE's share."""
    modal = first_mode(stability.analyse(boom(135.0, **{"appendages.boom.zeta": 0.001})))
    p = boom(135.0, **{"appendages.boom.zeta": 0.001, "appendages.boom.damping": "distributed"})
    m = first_mode(stability.analyse(p))
    assert m["verdict"] == "flutter"
    assert m["growth_rate"] == pytest.approx(fe_135["distributed"].real, rel=1e-5)
    assert m["zeta_cr"] == pytest.approx(modal["zeta_cr"], rel=1e-9)
    assert m["zeta_modal"] == pytest.approx(0.001 * fe_135["beam_share"], rel=1e-5)
    assert m["zeta_modal"] < m["zeta_cr"] < 0.001


def test_zeta_cr_is_the_damping_at_which_the_fe_mode_is_neutral():
    """ζ_cr of the first three modes bending in the sun's plane at 150° on the boom_3axis hub against the FE
    reference's roots of Re λ(ζ) = 0 (modal damping in both; measured gaps 1e-6, 2e-6 and 7e-6), and the engine
    at ζ = ζ_cr is neutral (Re λ 3e-12 of |λ|)."""
    p = boom(150.0)
    mine = [m for m in stability.analyse(p)["modes"] if m["direction"] == 1][:3]
    for n, m in enumerate(mine):
        expected = critical_zeta(lambda z, n=n: fe_boom(150.0, 1250.0, z), n)
        assert m["zeta_cr"] == pytest.approx(expected, rel=1e-4)
    neutral = first_mode(stability.analyse(boom(150.0, **{"appendages.boom.zeta": mine[0]["zeta_cr"]})))
    assert abs(neutral["growth_rate"]) < 1e-9 * neutral["f_hz"] * 2 * math.pi


@pytest.mark.slow
@pytest.mark.parametrize("theta0", [135.0, 45.0])
def test_work_of_the_thermal_load_per_cycle_has_the_verdicts_sign(theta0):
    """The slope feedback's modal load Q = (load) e does work ∫ q̇·Q dt on the modes; over whole late cycles it
    is positive when ``stability`` says flutter and negative when it says stable."""
    p = boom(theta0, **{"hub.J_hub": STIFF})
    verdict = first_mode(stability.analyse(p))["verdict"]
    model = build_model(p)
    dt, K = 0.05, 40000
    st = Stepper(model, dt, p["sun.S0"], True)
    z, q = model.initial_state(), np.array([1.0, 0, 0, 0])
    rec = (np.empty((K + 1, model.n_state)), np.empty((K + 1, 4)), np.empty((K + 1, model.n_input)),
           np.empty((K + 1, 1)))
    st.advance(z, q, K, np.ones(1), np.array([p["sun.direction"]]), np.zeros((1, 3)), rec)
    Z, W = rec[0], rec[2]
    V, _ = model.velocities(Z, W)
    power = np.einsum("ki,ki->k", V[:, 3:], Z[:, model.layout.e] @ model.slope.load.T)
    period = 1.0 / first_mode(stability.analyse(p))["f_hz"]
    t = np.arange(K + 1) * dt
    cycles = (t >= t[-1] - 10 * period)
    work = np.trapezoid(power[cycles], t[cycles])
    assert (work > 0) == (verdict == "flutter")
    assert verdict == ("flutter" if theta0 > 90 else "stable")


def test_one_mode_limit_is_the_single_mode_cubic():
    """N_modes = 1 on a stiff hub: the engine's structural eigenvalues are the roots of
    τs³ + (1 + 2ζωτ)s² + (2ζω + ω²τ)s + ω²(1 − g) = 0 with g = c_M κ φ'(L)²/(2ω²) from the FE reference's
    mass-normalised first mode, and ζ_cr is the Routh–Hurwitz root of 2ζ(1 + 2ζB + B²) + Bg = 0."""
    c_M, dTdS, tau = tube_constants(**TUBE)
    for theta0 in (135.0, 60.0, 170.0):
        p = boom(theta0, **{"hub.J_hub": [1e12, 0, 0, 0, 1e12, 0, 0, 0, 1e12], "appendages.boom.N_modes": 1})
        fe = FlutterFE.build(I_hub=1e12, R_sc=1.0, L=7.5, rhoA=0.087, EI=84.0, m_tip=1.5, c_M=c_M, tau=tau,
                             kappa=math.cos(math.radians(theta0)) * dTdS * 1367.0, n_el=60)
        omega, g = fe.single_mode_gain(0)
        root = next(r for r in cubic_roots(omega, 0.0, tau, g) if r.imag > 0)
        res = stability.analyse(p)
        for d in (1, 2):  # a tube has the same gain in both bending directions
            m = first_mode(res, d)
            assert m["growth_rate"] == pytest.approx(root.real, rel=1e-6)  # measured 1.5e-8
            assert m["f_hz"] * 2 * math.pi == pytest.approx(abs(root), rel=1e-6)
        B = omega * tau
        zeta_cr = max(0.0, (-(1 + B**2) + math.sqrt((1 + B**2) ** 2 - 4 * B * B * g)) / (4 * B))
        assert first_mode(res)["zeta_cr"] == pytest.approx(zeta_cr, rel=1e-6, abs=1e-12)  # measured 2.5e-8


def test_live_plant_steps_the_slope_feedback_like_the_batch_run():
    """The live plant at θ0 = 135° after a sunrise set through its input matches simulate (same step, same
    inputs), and differs from the plant without feedback."""
    p = boom(135.0, **{"sun.mode": "dark"})
    plant = SpacecraftPlant(p, dt=0.05)
    plant.set_illumination(1.0)
    plant.step(4000)
    live = plant.outputs()
    batch = simulate(p, duration=200.0, dt=0.05, illumination=lambda t: np.ones_like(t))
    assert live["boom.tip_y"] == pytest.approx(batch["boom.tip_y"][-1], rel=1e-12)
    off = SpacecraftPlant(config.validate({"appendages.boom.thermal.slope_feedback": False}, base=p), dt=0.05)
    off.set_illumination(1.0)
    off.step(4000)
    assert abs(off.outputs()["boom.tip_y"] - live["boom.tip_y"]) > 1e-4 * abs(live["boom.tip_y"])


def test_stability_cli_json_and_map(tmp_path):
    cfg = tmp_path / "boom.yaml"
    cfg.write_text(open("config/boom_3axis.yaml").read())
    out = run_here("stability", cfg, "--set", "sun.direction=[-0.7071067811865476,0.7071067811865476,0.0]",
                   "--set", "appendages.boom.zeta=0.0005",
                   "--json", tmp_path / "s.json", "--sun-angle", "0:180:5", "--plot", tmp_path / "m.png")
    assert out.returncode == 0, out.stderr
    res = json.loads((tmp_path / "s.json").read_text())
    assert res["flutter"] is True and res["growth_rate_max"] > 0
    assert all(len(e) == 2 for e in res["eigenvalues"])
    m = first_mode(res)
    assert m["verdict"] == "flutter" and m["zeta_modal"] == pytest.approx(0.0005) and m["zeta_modal"] < m["zeta_cr"]
    assert 6e-4 < m["zeta_cr"] < 7.5e-4  # the paper's boom at 135°: 6.56e-4 (the FE reference, above)
    rows = res["map"]["rows"]
    assert [r["verdict"] for r in rows] == ["stable", "stable", "stable", "flutter", "flutter"]
    assert (tmp_path / "m.png").stat().st_size > 10_000


@pytest.mark.parametrize("args, message", [
    (["--sun-angle", "nan:90:5"], "finite"),
    (["--sun-angle", "0:inf:5"], "finite"),
    (["--sun-angle", "90:0:5"], "A <= B"),
    (["--sun-angle", "0:400:5"], "A <= B"),
    (["--sun-angle", "0:90:0"], "N must be"),
    (["--sun-angle", "0:90"], "A:B:N"),
    (["--sun-angle", "0:90:x"], "integer N"),
    (["--plot", "m.png"], "--sun-angle"),
    (["--sun-angle", "0:90:3", "--appendage", "nope"], "no appendage named"),
    (["--json", "s.txt"], "must end in .json"),
    (["--set", "appendages.boom.kind=panel", "--set", "appendages.boom.thermal.model=honeycomb_panel",
      "--set", "sun.direction=[0.0,0.0,1.0]"], "no appendage is heated"),
])
def test_bad_input_is_one_line_and_exit_2(args, message, tmp_path):
    out = run_here("stability", "config/boom_3axis.yaml", *[a.replace("m.png", str(tmp_path / "m.png")) for a in args])
    assert out.returncode == 2
    assert message in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_bad_input_in_a_real_process():
    out = run_process("stability", "config/boom.yaml")
    assert out.returncode == 2 and "3-axis" in out.stderr
    assert "Traceback" not in out.stderr and len(out.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("theta0", [135.0, 45.0])
def test_static_equilibrium_matches_the_fe_beam(theta0):
    """The export's equilibrium in full sun (the uniform gradient bends the boom, the bent boom's slope changes its
    own heating, the quasistatic slope included) against the FE beam's static solve
    (K + κ F_T S_g) Y = F_T 1 ΔT̄ with ΔT̄ = dΔT_ss/dS S sin θ0, and against the late mean of a decaying run."""
    p = boom(theta0, **{"hub.J_hub": STIFF})
    lin = linearize_spacecraft(p)
    tip = lin.y_op[lin.outputs.index("boom.tip_y")]
    c_M, dTdS, tau = tube_constants(**TUBE)
    th = math.radians(theta0)
    fe = FlutterFE.build(I_hub=1e9, R_sc=1.0, L=7.5, rhoA=0.087, EI=84.0, m_tip=1.5, c_M=c_M, tau=tau,
                         kappa=math.cos(th) * dTdS * 1367.0)
    dT_bar = dTdS * 1367.0 * math.sin(th)
    Kb = fe.K[1:, 1:] + fe.kappa * fe.F_T[1:] @ fe.S_g[:, 1:]
    Y = np.linalg.solve(Kb, fe.F_T[1:].sum(axis=1) * dT_bar)
    assert tip == pytest.approx(Y[fe.tip_slope_dof - 2], rel=1e-4)
    no_slope = np.linalg.solve(fe.K[1:, 1:], fe.F_T[1:].sum(axis=1) * dT_bar)[fe.tip_slope_dof - 2]
    assert abs(tip - no_slope) > 1e-3 * abs(tip)  # the slope term moves the equilibrium


@pytest.mark.parametrize("theta0", [135.0, 45.0])
def test_fd_thermal_model_takes_the_slope_feedback_too(theta0):
    """boom_tube_fd with slope feedback (the slope part lags with the section's lag model): the oscillation after
    a sunrise grows away from the sun and decays towards it at the lag model's rate (measured 5e-6 and 4e-5; the
    uniform part, the FD solution, is steady by then and the perturbation is the same linear system)."""
    p = boom(theta0, **{"hub.J_hub": STIFF, "appendages.boom.thermal.model": "boom_tube_fd"})
    out = simulate(p, duration=2000.0, dt=0.05)
    t, y = out["t"], out["boom.tip_y"]
    late = t > 400.0
    period_samples = int(round(1.0 / (0.0956 * 0.05)))
    trend = np.convolve(y, np.ones(period_samples) / period_samples, mode="same")
    rate = envelope_rate(t[late][period_samples:-period_samples], (y - trend)[late][period_samples:-period_samples])
    lag = first_mode(stability.analyse(boom(theta0, **{"hub.J_hub": STIFF})))["growth_rate"]
    assert rate == pytest.approx(lag, rel=0.01)


@pytest.mark.parametrize("kind, model", [("boom", "boom_tube"), ("boom", "honeycomb_panel"),
                                         ("panel", "honeycomb_panel"), ("panel", "generic")])
def test_slope_gain_is_the_incidence_law_differentiated_along_the_tilt(kind, model):
    """G_jl = ∂ΔT_target,j/∂ε with the section tilted by a slope ε along b_l: the incidence law (ThermalTable, the
    engine's targets) seen from the tilted frame, s' = s − ε((s·a) b_l − (s·b_l) a), by central differences."""
    _, p = config.load_yaml("config/boom_3axis.yaml")
    p = config.validate({"appendages.boom.kind": kind, "appendages.boom.thermal.model": model}, base=p)
    m = build_model(p)
    geo = m.appendages[0]
    rng = np.random.default_rng(1)
    for _ in range(5):
        s = rng.normal(size=3)
        s /= np.linalg.norm(s)
        nu = rng.uniform(0.3, 1.0)
        G = m.slope.gains(s, nu, 1367.0)[0]
        for l_, b in enumerate(geo.directions):
            eps = 1e-6
            tilt = (s @ geo.axis) * b - (s @ b) * geo.axis
            fd = (m.table.targets(s - eps * tilt, nu, 1367.0)[0] - m.table.targets(s + eps * tilt, nu, 1367.0)[0])
            fd /= 2 * eps
            scale = np.abs(G).max()
            assert G[: geo.n_dir, l_] == pytest.approx(fd, abs=1e-6 * scale), (kind, model, l_)


def _switched_sun_gap(dt):
    """Tip gap between a plant whose sun moves from 135° to 45° at t = 100 s (its gain then differs from the
    reference one: the held deviation, averaged over each step) and a plant configured at 45° (exact step) started
    from the same state, over 400 s, relative to the tip's size."""
    a = SpacecraftPlant(boom(135.0, **{"hub.J_hub": STIFF, "sun.mode": "dark"}), dt=dt)
    a.set_illumination(1.0)
    a.step(int(round(100 / dt)))
    b = SpacecraftPlant(boom(45.0, **{"hub.J_hub": STIFF, "sun.mode": "dark"}), dt=dt)
    b.set_illumination(1.0)
    b.z, b.q, b.k = a.z.copy(), a.q.copy(), a.k
    th = math.radians(45.0)
    a.set_sun_vector([math.cos(th), math.sin(th), 0.0])
    gap, size = 0.0, 0.0
    for _ in range(400):
        a.step(int(round(1 / dt)))
        b.step(int(round(1 / dt)))
        ya, yb = a.outputs()["boom.tip_y"], b.outputs()["boom.tip_y"]
        gap, size = max(gap, abs(ya - yb)), max(size, abs(yb))
    return gap / size


def test_a_gain_away_from_the_reference_is_second_order_in_dt():
    """The kernel's slope feedback beyond the reference gain (a sun moved in B, an inertial sun as the attitude
    changes, a penumbra) against the exact step at that gain: 3e-6 of the tip at dt = 0.05 s, 4× less at half the
    step (a held start value alone gives 3e-4, halving)."""
    coarse, fine = _switched_sun_gap(0.05), _switched_sun_gap(0.025)
    assert coarse < 1e-5
    assert coarse / fine == pytest.approx(4.0, rel=0.15)
