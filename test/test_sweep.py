"""Parameter studies: the paper's Fig 6 / Fig 11 trends, Boley's B → 0 limit, Monte Carlo, Dask, the CLI.

Trend assertions are made on sweep output (the real local process pool or a
real Dask LocalCluster on loopback), and numbers are checked against
independent derivations: Eq 16 written out by hand, the single-mode solution
of a first-order thermal load, and the modal solution for a step load.
"""

from __future__ import annotations

import math
import subprocess
import sys
import threading
import time

import numpy as np
import psutil
import pyarrow.csv as pacsv
import pyarrow.parquet as pq
import pytest
from scipy.linalg import eigh

import procs
from thermal_attitude import cli
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.presets import BOOM, SOLAR_PANEL, coupled_model, thermal_model
from thermal_attitude.model.planar.simulate import simulate
from thermal_attitude.studies import metrics
from thermal_attitude.studies import sweep as S


def column(rows, key):
    return np.array([r[key] for r in rows])


def assert_same_rows(a: list[dict], b: list[dict]) -> None:
    """Exactly equal rows; NaN equals NaN, and a CSV null (None) reads as NaN."""
    def norm(rows):
        return [{k: math.nan if v is None else v for k, v in r.items()} for r in rows]

    assert [list(r) for r in a] == [list(r) for r in b]
    np.testing.assert_equal(norm(a), norm(b))


# --- the paper's studies -----------------------------------------------------


@pytest.fixture(scope="module")
def fig6():
    """The paper's Fig 6 grid (15 points, I_hub 125–12,500 kg m²), 600 s each, on the local pool."""
    preset, vary = S.PAPER_STUDIES["fig6"]
    assert preset == "boom" and len(vary["hub.I_hub"]) == 15
    return S.run_grid(BOOM, vary, 600.0, 0.01, workers=2)


@pytest.fixture(scope="module")
def fig11():
    """Fig 11: panel length 1–30 m (6 points, log-spaced), 300 s each."""
    return S.run_grid(SOLAR_PANEL, {"appendage.L": np.geomspace(1.0, 30.0, 6)}, 300.0, 0.01, workers=2)


def assert_disturbance_at_the_system_frequency(rows):
    """Paper: the disturbance is "at the fundamental frequency of the combined rigid-hub/flexible-appendage system".

    The frequency counted from the simulated jitter must match the coupled
    eigenfrequency to 0.2 %, and lie within 1 % of the gap to the fixed-base
    frequency (it tells the two apart even where they differ by 0.1 %).
    Higher-mode content shifts individual zero crossings, which limits the
    count over ~10 cycles to a few 1e-4.
    """
    f_meas, f_sys, f_fixed = (column(rows, k) for k in ("f_measured_Hz", "f_system_Hz", "f_fixed_Hz"))
    np.testing.assert_allclose(f_meas, f_sys, rtol=2e-3)
    np.testing.assert_array_less(np.abs(f_meas - f_sys), 0.01 * (f_sys - f_fixed))


def test_fig6_frequency_decreases_to_the_fixed_base_frequency_from_above(fig6):
    ratio, f_sys, f_fixed = column(fig6, "I_ratio"), column(fig6, "f_system_Hz"), column(fig6, "f_fixed_Hz")
    assert ratio[0] == pytest.approx(1.0, abs=0.05) and ratio[-1] == pytest.approx(100.0, rel=0.05)
    assert np.all(np.diff(ratio) > 0)
    assert np.all(np.diff(f_sys) < 0)
    assert np.all(f_sys > f_fixed) and np.ptp(f_fixed) == 0.0
    assert (f_sys[0] - f_fixed[0]) / f_fixed[0] > 0.3
    assert (f_sys[-1] - f_fixed[-1]) / f_fixed[-1] < 0.01
    assert_disturbance_at_the_system_frequency(fig6)


def test_fig6_pointing_error_and_jitter_vanish_as_the_inertia_ratio_grows(fig6):
    theta_ss, jitter = column(fig6, "theta_ss_deg"), column(fig6, "jitter_pp_deg")
    assert np.all(np.diff(theta_ss) < 0) and np.all(np.diff(jitter) < 0)
    assert theta_ss[-1] < 0.03 * theta_ss[0] and jitter[-1] < 0.05 * jitter[0]
    # Eq 16: θ_ss I_sc does not depend on I_hub
    np.testing.assert_allclose(theta_ss * column(fig6, "I_sc"), theta_ss[0] * fig6[0]["I_sc"], rtol=1e-12)
    assert np.all(column(fig6, "theta_peak_deg") > theta_ss)


def test_fig11_frequency_falls_and_pointing_error_and_jitter_grow_with_panel_length(fig11):
    assert np.all(np.diff(column(fig11, "f_system_Hz")) < 0)
    assert np.all(np.diff(column(fig11, "theta_ss_deg")) > 0)
    assert np.all(np.diff(column(fig11, "jitter_pp_deg")) > 0)
    # a longer panel has a lower B and so a larger peak/quasistatic ratio (Fig 11 discussion)
    assert np.all(np.diff(column(fig11, "B")) < 0)
    assert np.all(np.diff(column(fig11, "theta_peak_over_qs")) > 0)
    assert_disturbance_at_the_system_frequency(fig11)


def test_each_point_samples_its_own_fundamental_finely_enough(fig11):
    dt, f = column(fig11, "dt_s"), column(fig11, "f_system_Hz")
    assert dt[0] < 0.01 and dt[-1] == 0.01  # the 1 m panel (12 Hz) gets a finer step
    assert np.all(1.0 / (f * dt) >= S.SAMPLES_PER_PERIOD)
    k = np.round(0.01 / dt)
    np.testing.assert_allclose(0.01 / k, dt, rtol=1e-15)  # integer divisors of dt_max: shared grid
    finer = k > 1
    assert np.all(1.0 / (f[finer] * 0.01 / (k[finer] - 1)) < S.SAMPLES_PER_PERIOD)  # the largest such step


# --- Boley's limit B → 0 -----------------------------------------------------------


def step_response_modal_amplitudes(params: dict) -> tuple[float, np.ndarray]:
    """θ_ss and the coupled-mode amplitudes c_k of θ(t) = θ_ss + Σ c_k cos ω_k t for a step M_T (τ → 0).

    An instantaneous M_T step gives M ΔX = G M_Tss (integrate Eq 20 twice
    across the step); the motion is then free vibration about the static
    state (θ_ss, q = 0).  Undamped; the rigid-body component vanishes (H = 0).
    """
    thermal = thermal_model(params)
    model = coupled_model(params, thermal)
    M_Tss = thermal.c_M * thermal.dT_steady(params["thermal.S0"])
    theta_ss = model.theta_ss(M_Tss)
    d0 = np.linalg.solve(model.M, model.G) * M_Tss
    d0[0] -= theta_ss
    w2, modes = eigh(model.K, model.M)
    c = modes[0] * (modes.T @ model.M @ d0)
    return theta_ss, c[np.argsort(w2)][1:]


@pytest.mark.parametrize("preset", [BOOM, SOLAR_PANEL], ids=["boom", "panel"])
def test_peak_over_quasistatic_attitude_tends_to_two_as_B_goes_to_zero(preset):
    """B is driven down with a shorter τ (generic thermal model, smaller L_char, Eq 2); undamped, as the analysis."""
    base = {**preset, "thermal.model": "generic", "appendage.zeta": 0.0}
    rows = S.run_grid(base, {"thermal.L_char": np.geomspace(1e-2, 3e-5, 6)}, 600.0, 0.01, workers=0)
    B, ratio = column(rows, "B"), column(rows, "theta_peak_over_qs")
    assert np.all(np.diff(B) < 0) and B[-1] < 0.01 and B[0] > 0.6
    # grows as B falls, up to a plateau where the sampled phase of the higher modes moves the peak by ~1e-5
    assert np.all(np.diff(ratio) > -1e-4)
    theta_ss, c = step_response_modal_amplitudes(P.validate(base))
    # Higher modes can add to or take from the single-mode answer by at most their amplitude; the fundamental
    # carries |c_1| (slightly more than θ_ss).  delta bounds the departure from a single-mode response.
    delta = (np.sum(np.abs(c)) - theta_ss) / theta_ss
    assert 0 < delta < 0.06
    upper, lower = 1 + np.sum(np.abs(c)) / theta_ss, 1 + (abs(c[0]) - np.sum(np.abs(c[1:]))) / theta_ss
    assert lower - 1e-9 <= ratio[-1] <= upper + 1e-9
    assert ratio[-1] == pytest.approx(2.0, abs=delta)
    eq22 = rows[-1]["amplification_eq22"]
    assert eq22 == pytest.approx(1 + 1 / math.sqrt(1 + B[-1] ** 2), rel=1e-15)
    assert abs(ratio[-1] - eq22) <= delta + (2.0 - eq22)
    # At finite B the single-mode solution of θ'' + ω²θ = ω²θ_qs(t), θ_qs = θ_ss(1 − e^{−t/τ}), peaks at
    # 1 + 1/√(1 + (ωτ)²): Eq 22 with B read as ωτ.  The sweep follows it within delta at every B.
    omega_tau = 2 * np.pi * column(rows, "f_system_Hz") * column(rows, "tau_s")
    np.testing.assert_array_less(np.abs(ratio - (1 + 1 / np.sqrt(1 + omega_tau**2))), delta)


# --- one point = one simulate run ------------------------------------------------


def eq16_theta_ss_boom(p: dict) -> float:
    """Eq 16 with I_sc from Eq 9 and M_Tss from Eq 23 and 25, written out (rad)."""
    R, L, rhoA, EI, m_tip = (p[k] for k in ("hub.R_sc", "appendage.L", "appendage.rhoA", "appendage.EI",
                                            "appendage.m_tip"))
    r, h = p["thermal.R_tube"], p["thermal.h_wall"]
    tau = r**2 * p["thermal.rho"] * p["thermal.c"] / p["thermal.k"]
    dT_ss = p["thermal.absorptivity"] * p["thermal.S0"] * tau / (p["thermal.rho"] * p["thermal.c"] * h)
    E = EI / (math.pi * r**3 * h)
    M_Tss = 0.5 * math.pi * E * p["thermal.alpha_cte"] * h * r**2 * dT_ss
    I_sc = p["hub.I_hub"] + rhoA * ((R + L) ** 3 - R**3) / 3 + m_tip * (R + L) ** 2
    return M_Tss / (2 * EI * I_sc) * (rhoA * (R * L**3 / 3 + L**4 / 4) + m_tip * (R * L**2 + L**3))


def test_a_sweep_point_equals_a_single_simulate_run_of_that_point(fig6):
    row = fig6[7]  # I_hub = 1250 kg m², the paper's hub; computed in a worker process of the local pool
    assert row["hub.I_hub"] == pytest.approx(1250.0, rel=1e-12)
    p = P.validate({"hub.I_hub": row["hub.I_hub"]}, base=P.validate(BOOM))
    assert row == {"hub.I_hub": row["hub.I_hub"], **metrics.point_metrics(p, 600.0, row["dt_s"])}
    out = simulate(p, duration=600.0, dt=row["dt_s"])
    assert row["theta_peak_deg"] == math.degrees(np.max(np.abs(out["theta"])))
    assert row["T_TID_peak_Nm"] == np.max(np.abs(out["T_TID"]))
    assert row["theta_ss_deg"] == pytest.approx(math.degrees(eq16_theta_ss_boom(p)), rel=1e-12)
    assert row["theta_ss_deg"] == pytest.approx(math.degrees(out["theta_qs"][-1]), rel=1e-9)  # 27 τ into the run
    assert row["tip_qs_m"] == pytest.approx(-out["M_T"][-1] * 7.5**2 / (2 * 84.0), rel=1e-9)  # Eq 14
    assert row["jitter_pp_deg"] == math.degrees(np.ptp(out["theta"] - out["theta_qs"]))
    # the paper's boom: 0.10 Hz, B = 1.45
    assert row["f_system_Hz"] == pytest.approx(0.100, abs=0.001) and row["B"] == pytest.approx(1.45, abs=0.01)


def test_each_point_steps_at_a_whole_fraction_of_dt_with_enough_samples_per_period():
    assert S.sampling_step(0.1, 0.01) == 0.01
    assert S.sampling_step(12.0, 0.01) == 0.01 / 6 and S.sampling_step(12.01, 0.01) == 0.01 / 7


# --- Monte Carlo -----------------------------------------------------------------------

MC = {
    "appendage.EI": S.Distribution("normal", 84.0, 4.2),
    "thermal.absorptivity": S.Distribution("uniform", 0.27, 0.33),
    "hub.I_hub": S.Distribution("lognormal", 1250.0, 0.2),
}


def test_monte_carlo_is_reproducible_and_independent_of_the_workers():
    a = S.run_samples(BOOM, MC, 24, 1, 120.0, 0.05, workers=2)
    b = S.run_samples(BOOM, MC, 24, 1, 120.0, 0.05, workers=0)
    c = S.run_samples(BOOM, MC, 24, 2, 120.0, 0.05, workers=0)
    assert_same_rows(a, b)
    assert column(a, "appendage.EI").tolist() != column(c, "appendage.EI").tolist()
    assert column(a, "sample").tolist() == list(range(24))
    drawn = S.draw_samples(MC, 24, 1)
    for key in MC:
        assert column(a, key).tolist() == drawn[key].tolist()
    # a parameter's draws do not depend on which others are sampled, or their order
    alone = S.draw_samples({"hub.I_hub": MC["hub.I_hub"]}, 24, 1)
    assert alone["hub.I_hub"].tolist() == drawn["hub.I_hub"].tolist()
    # boom physics (Eq 16, 23, 25): θ_ss ∝ absorptivity / I_sc, independent of EI (E cancels)
    k = column(a, "theta_ss_deg") * column(a, "I_sc") / column(a, "thermal.absorptivity")
    np.testing.assert_allclose(k, k[0], rtol=1e-12)
    assert np.ptp(column(a, "appendage.EI")) > 5.0


def test_distributions_draw_what_they_say():
    n = 20000
    d = S.draw_samples(MC, n, 7)
    assert abs(d["appendage.EI"].mean() - 84.0) < 4 * 4.2 / math.sqrt(n)
    assert d["appendage.EI"].std() == pytest.approx(4.2, rel=0.03)
    assert 0.27 <= d["thermal.absorptivity"].min() and d["thermal.absorptivity"].max() < 0.33
    assert d["thermal.absorptivity"].mean() == pytest.approx(0.30, abs=4 * 0.06 / math.sqrt(12 * n))
    ln = np.log(d["hub.I_hub"])
    assert np.median(d["hub.I_hub"]) == pytest.approx(1250.0, rel=0.01) and ln.std() == pytest.approx(0.2, rel=0.03)


def test_percentiles():
    rows = [{"theta_ss_deg": float(v), "theta_peak_deg": float(2 * v), "jitter_pp_deg": float(-v)} for v in range(101)]
    table = S.percentiles(rows)
    assert table["theta_ss_deg"] == {5: 5.0, 50: 50.0, 95: 95.0, 99: 99.0}
    assert table["jitter_pp_deg"][5] == -95.0


# --- Dask ---------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def dask_cluster():
    from dask.distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        yield cluster


@pytest.mark.slow
def test_dask_and_local_runs_give_identical_results(dask_cluster):
    address = dask_cluster.scheduler_address
    assert address.startswith("tcp://127.0.0.1:")
    vary = {"hub.I_hub": [200.0, 1250.0], "appendage.m_tip": [0.0, 1.5, 3.0]}
    on_dask = S.run_grid(BOOM, vary, 120.0, 0.02, scheduler=address)
    assert_same_rows(on_dask, S.run_grid(BOOM, vary, 120.0, 0.02, workers=2))
    assert [(r["hub.I_hub"], r["appendage.m_tip"]) for r in on_dask] == [
        (i, m) for i in (200.0, 1250.0) for m in (0.0, 1.5, 3.0)]
    mc = S.run_samples(BOOM, MC, 16, 3, 120.0, 0.05, scheduler=address)
    assert_same_rows(mc, S.run_samples(BOOM, MC, 16, 3, 120.0, 0.05, workers=0))
    assert "evaluate_chunk" in dask_cluster.scheduler.task_prefixes  # the work ran on the cluster


@pytest.mark.slow
def test_a_killed_worker_is_a_clear_error():
    """SIGKILL one local worker (a process this test's sweep started, by pid) while the sweep runs.

    Workers are forked by the fork server, a child of this process, so they are
    the new grandchildren.
    """
    outcome = {}

    def sweep():
        try:
            S.run_grid(BOOM, {"hub.I_hub": [500.0, 1000.0, 1500.0, 2000.0]}, 600.0, 0.002, workers=2)
        except Exception as exc:  # noqa: BLE001 - the test inspects it
            outcome["error"] = exc

    me = psutil.Process()
    known = {c.pid for c in me.children(recursive=True)}
    runner = threading.Thread(target=sweep)
    runner.start()
    victim, deadline = None, time.monotonic() + 60.0
    while victim is None and runner.is_alive() and time.monotonic() < deadline:
        for child in me.children(recursive=True):
            try:
                if child.pid not in known and child.ppid() != me.pid:
                    victim = child
            except psutil.NoSuchProcess:
                continue
        time.sleep(0.02)
    assert victim is not None, "no worker process appeared"
    victim.kill()
    runner.join(120.0)
    assert not runner.is_alive()
    assert isinstance(outcome.get("error"), OSError) and "a sweep worker process died" in str(outcome["error"])


@pytest.mark.parametrize("method", ["forkserver", "spawn"])
def test_local_workers_start_with_the_configured_method(monkeypatch, method):
    monkeypatch.setattr(S, "START_METHOD", method)
    assert S._context().get_start_method() == method


def test_an_unreachable_scheduler_is_a_clear_error(monkeypatch):
    monkeypatch.setattr(S, "DASK_CONNECT_TIMEOUT", "1s")
    with pytest.raises(OSError, match="cannot reach the Dask scheduler at 'tcp://127.0.0.1:9'"):
        S.run_grid(BOOM, {"hub.I_hub": [1250.0]}, 10.0, 0.05, scheduler="tcp://127.0.0.1:9")


# --- command line -------------------------------------------------------------------------


def run_cli(*args) -> subprocess.CompletedProcess:
    env = procs.ros_env()
    return subprocess.run([sys.executable, "-m", "thermal_attitude.cli", "sweep", *args], cwd=procs.REPO_ROOT,
                          env=env, capture_output=True, text=True, timeout=300)


@pytest.mark.slow
def test_cli_grid_writes_parquet_equal_to_the_api(tmp_path):
    out = tmp_path / "fig6.parquet"
    res = run_cli("config/boom.yaml", "--vary", "hub.I_hub=125:12500:3:log", "--duration", "120", "--dt", "0.05",
                  "--workers", "2", "--out", str(out))
    assert res.returncode == 0, res.stderr
    assert res.stderr == ""  # no progress bar when stderr is not a terminal
    assert "wrote 3 grid points" in res.stdout and "jitter_pp_deg" in res.stdout
    table = pq.read_table(out).to_pylist()
    _, base = P.load_yaml(procs.REPO_ROOT / "config" / "boom.yaml")
    expected = S.run_grid(base, {"hub.I_hub": np.geomspace(125, 12500, 3)}, 120.0, 0.05, workers=0)
    assert_same_rows(table, expected)


@pytest.mark.slow
def test_cli_monte_carlo_prints_percentiles_and_writes_every_sample(tmp_path):
    out = tmp_path / "mc.csv"
    args = ("config/boom.yaml", "--sample", "appendage.EI=normal:84:4.2", "--sample", "hub.I_hub=uniform:1000:1500",
            "--samples", "12", "--seed", "5", "--duration", "60", "--dt", "0.05", "--workers", "2",
            "--out", str(out))
    res = run_cli(*args)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert lines[1].split() == ["p5", "p50", "p95", "p99"]
    rows = pacsv.read_csv(out).to_pylist()
    _, base = P.load_yaml(procs.REPO_ROOT / "config" / "boom.yaml")
    dists = {"appendage.EI": S.Distribution("normal", 84.0, 4.2), "hub.I_hub": S.Distribution("uniform", 1000, 1500)}
    expected = S.run_samples(base, dists, 12, 5, 60.0, 0.05, workers=0)
    assert_same_rows(rows, expected)
    table = S.percentiles(expected)
    for line, key in zip(lines[2:5], S.MC_REPORT, strict=True):
        name, *vals = line.split()
        assert name == key
        np.testing.assert_allclose([float(v) for v in vals], [table[key][q] for q in S.PERCENTILES], rtol=1e-5)


@pytest.mark.parametrize(("args", "message"), [
    (["--vary", "hub.Ihub=1:2:3"], "unknown parameter 'hub.Ihub' (did you mean 'hub.I_hub'?)"),
    (["--vary", "hub.I_hub=125:12500:0"], "count must be an integer >= 1, got 0"),
    (["--vary", "hub.I_hub=125:12500:2.5"], "count must be an integer >= 1"),
    (["--vary", "hub.I_hub=-1:12500:3:log"], "a log grid needs start and stop > 0"),
    (["--vary", "hub.I_hub=-1:12500:3"], "parameter 'hub.I_hub': got -1.0; allowed: (0, 1e+09] kg m^2"),
    (["--vary", "hub.I_hub=1:2"], "--vary expects KEY=START:STOP:COUNT[:log]"),
    (["--vary", "thermal.model=1:2:3"], "'thermal.model' is a choice, not a real number"),
    (["--vary", "thermal.model=generic,boom"], "parameter 'thermal.model': got 'boom'"),
    (["--vary", "sim.dt=0.01:0.1:3"], "'sim.dt' is set by --duration/--dt"),
    (["--sample", "appendage.EI=normal:84:-1"], "normal: sd must be > 0, got -1.0"),
    (["--sample", "appendage.EI=uniform:2:1"], "uniform: low must be < high"),
    (["--sample", "appendage.EI=gamma:2:1"], "unknown distribution 'gamma'"),
    (["--sample", "appendage.EI=normal:84:500", "--samples", "50"], "parameter 'appendage.EI': got -"),
    (["--sample", "appendage.EI=normal:84:4", "--samples", "0"], "number of samples must be an integer >= 1"),
    (["--sample", "appendage.EI=normal:84:4", "--seed", "-3"], "seed must be an integer >= 0"),
    (["--vary", "hub.I_hub=1:2:3", "--sample", "appendage.EI=normal:84:4"], "either --vary"),
    ([], "either --vary"),
    (["--vary", "hub.I_hub=1:2:3", "--vary", "hub.I_hub=4,5"], "parameter 'hub.I_hub' given twice"),
    (["--vary", "hub.I_hub=1:2:3", "--samples-per-period", "2"], "samples_per_period must be an integer >= 4"),
    (["--vary", "hub.I_hub=1:2:3", "--dt", "0"], "dt must be a finite number > 0"),
    (["--vary", "hub.I_hub=1:2:3", "--workers", "-1"], "workers must be an integer >= 0"),
])
def test_cli_bad_specification_is_a_clear_error(tmp_path, capsys, args, message):
    status = cli.main(["sweep", "config/boom.yaml", *args, "--out", str(tmp_path / "x.csv")])
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith("thermal-attitude sweep: error: ") and message in err, err
    assert err.count("\n") == 1
    assert not (tmp_path / "x.csv").exists()


@pytest.mark.parametrize(("out", "message"), [("x.txt", "--out must end in .csv or .parquet"),
                                               ("missing/x.csv", "does not exist")])
def test_cli_bad_output_path_fails_before_any_work(tmp_path, capsys, out, message):
    status = cli.main(["sweep", "config/boom.yaml", "--vary", "hub.I_hub=1:2:3", "--out", str(tmp_path / out)])
    assert status == 2 and message in capsys.readouterr().err


def test_progress_bar_counts_every_point(capsys):
    S.run_grid(BOOM, {"hub.I_hub": [500.0, 1000.0, 1500.0]}, 20.0, 0.05, workers=0, progress=True)
    assert "3/3" in capsys.readouterr().err


def test_string_parameters_are_varied_as_lists():
    rows = S.run_grid(BOOM, {"thermal.tau_model": ["eq2", "tube"]}, 60.0, 0.05, workers=0)
    assert [r["thermal.tau_model"] for r in rows] == ["eq2", "tube"]
    boom = thermal_model(P.validate(BOOM))
    assert column(rows, "tau_s").tolist() == [boom.tau_eq2, boom.tau_tube]
    assert boom.tau_eq2 != boom.tau_tube
