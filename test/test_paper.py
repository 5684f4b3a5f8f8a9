"""``thermal-attitude paper``: the table against the paper, with every gap over 2 % explained.

Tolerances.  The paper prints 2–4 significant digits.  Where we agree, we assert |rel. diff| ≤ 2 %
(every such row is in fact within 1.8 %, most within 0.5 %).  The gaps over 2 % are asserted to be
what docs/validation.md says they are, by recomputing the paper's value from the stated cause:

* boom θ_ss, tip_qs, tip p-p, jitter (−19…−21 %): all ∝ M_Tss.  One common factor brings all four
  within the paper's printed precision (±½ unit of the last digit), and the handbook modulus of
  304 stainless, E = 193 GPa, instead of the E = EI/(πR³h) = 152 GPa that Table 1's EI implies,
  reproduces each within 3.5 %; the ratio tip_qs/θ_ss, which
  does not depend on M_Tss, agrees within 0.5 %.
* panel ΔT_ss, tip_qs, θ_ss, tip p-p, jitter (+2…+9 %): all ∝ ΔT_ss; with S0 set so that ΔT_ss = 3.3 K every
  one lands within the paper's printed precision.
* panel τ (+3.0 %): c = 896 J/(kg K) (6061-T6 handbook value) instead of 921 gives 1.99 s, and then
  B rounds to the paper's 0.65.
* boom τ_tube (−3.2 %): the paper's 21.93 s and 22.02 s imply a radiation term of Eq 24 that is
  9.4 times smaller than Eq 24 evaluated with Table 1.
"""

import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import brentq

from thermal_attitude.cli import main
from thermal_attitude.model import params as P
from thermal_attitude.model.planar.presets import PRESETS, thermal_model
from thermal_attitude.studies import metrics, paper, thermal_fd_study

# The paper's values, transcribed here independently of paper.py (Applications section).
PUBLISHED = {
    "boom": {"tau_s": "22.02", "tau_tube_s": "21.93", "dT_ss_K": "11", "f_fixed_Hz": "0.096", "B": "1.45",
             "f_system_Hz": "0.10", "tip_qs_ss_m": "-0.34", "tip_pp_m": "0.05", "f_tip_Hz": "0.10",
             "theta_ss_deg": "0.20", "jitter_pp_deg": "0.03"},
    "solar_panel": {"tau_s": "1.99", "dT_ss_K": "3.3", "f_fixed_Hz": "0.21", "B": "0.65", "f_system_Hz": "0.24",
                    "tip_qs_ss_m": "-0.22", "tip_pp_m": "0.12", "f_tip_Hz": "0.24", "theta_ss_deg": "0.23",
                    "jitter_pp_deg": "0.15"},
}
NOT_REPORTED = {"M_Tss_Nm", "T_TID_peak_Nm"}
KNOWN_GAPS = {
    "boom": {"tau_tube_s", "tip_qs_ss_m", "tip_pp_m", "theta_ss_deg", "jitter_pp_deg"},
    "solar_panel": {"tau_s", "dT_ss_K", "tip_qs_ss_m", "tip_pp_m", "theta_ss_deg", "jitter_pp_deg"},
}
BOOM_MAGNITUDES = ("tip_qs_ss_m", "tip_pp_m", "theta_ss_deg", "jitter_pp_deg")
S0 = 1367.0


def half_unit(text: str) -> float:
    """Half a unit of the last printed digit: the rounding interval of a published value."""
    decimals = len(text.split(".")[1]) if "." in text else 0
    return 0.5 * 10.0**-decimals


def within_print(value: float, text: str) -> bool:
    return abs(value - float(text)) <= half_unit(text) * (1 + 1e-9)


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    """The table as ``thermal-attitude paper --json … --no-figures`` writes it, without the FD thermal rows
    (test_thermal_fd_study.py checks those); shared by the tests below."""
    path = tmp_path_factory.mktemp("paper") / "table.json"
    assert main(["paper", "--json", str(path), "--no-figures"]) == 0
    fd = thermal_fd_study.FD_ROWS
    return {app: {k: r for k, r in rows.items() if k not in fd} for app, rows in json.loads(path.read_text()).items()}


def test_paper_values_transcribed(table):
    assert set(table) == {"boom", "solar_panel"}
    for app, rows in PUBLISHED.items():
        assert set(table[app]) == set(rows) | NOT_REPORTED
        for key, text in rows.items():
            assert table[app][key]["paper"] == float(text), (app, key)
        for key in NOT_REPORTED:
            assert table[app][key]["paper"] is None and table[app][key]["rel_diff"] is None


def test_json_fields_numeric_with_units(table):
    units = ("_s", "_K", "_Nm", "_Hz", "_m", "_deg")
    for rows in table.values():
        for key, row in rows.items():
            assert key == "B" or key.endswith(units), key
            assert set(row) == {"ours", "paper", "rel_diff"}
            assert isinstance(row["ours"], float) and math.isfinite(row["ours"])
            if row["paper"] is not None:
                assert_allclose(row["rel_diff"], row["ours"] / row["paper"] - 1.0, rtol=1e-12)


def test_agreement_within_two_percent_except_explained_gaps(table):
    for app, rows in table.items():
        over = {k for k, r in rows.items() if r["rel_diff"] is not None and abs(r["rel_diff"]) > 0.02}
        assert over == KNOWN_GAPS[app], app
        assert {k for (a, k) in paper.NOTES if a == app} == over  # the printed table names every cause


def test_our_boom_values_from_table_1_by_hand(table):
    """θ_ss and tip_qs of the boom from Table 1 through Eq 2, 23, 25, 9, 14, 16, evaluated here."""
    R, h, rho, c, k, a_s, a_cte, EI = 9.53e-3, 2.03e-4, 8026.0, 502.0, 16.6, 0.30, 1.69e-5, 84.0
    L, rhoA, m, I_hub, R_sc = 7.5, 0.087, 1.5, 1250.0, 1.0
    tau = R**2 * rho * c / k
    dT = a_s * S0 * tau / (rho * c * h)
    M_Tss = 0.5 * math.pi * (EI / (math.pi * R**3 * h)) * a_cte * h * R**2 * dT
    I_sc = I_hub + rhoA * ((R_sc + L) ** 3 - R_sc**3) / 3 + m * (R_sc + L) ** 2
    theta = M_Tss / (2 * EI * I_sc) * (rhoA * (R_sc * L**3 / 3 + L**4 / 4) + m * (R_sc * L**2 + L**3))
    boom = table["boom"]
    assert_allclose(boom["M_Tss_Nm"]["ours"], M_Tss, rtol=1e-12)
    assert_allclose(boom["theta_ss_deg"]["ours"], math.degrees(theta), rtol=1e-12)
    assert_allclose(boom["tip_qs_ss_m"]["ours"], -M_Tss * L**2 / (2 * EI), rtol=1e-12)
    for app in table:  # the measured oscillation frequency is the system mode (the paper's point 3)
        assert_allclose(table[app]["f_tip_Hz"]["ours"], table[app]["f_system_Hz"]["ours"], rtol=1e-3)


def test_boom_gaps_are_one_factor_in_M_Tss(table):
    boom = table["boom"]
    lo = max((float(PUBLISHED["boom"][k]) - math.copysign(half_unit(PUBLISHED["boom"][k]), boom[k]["ours"]))
             / boom[k]["ours"] for k in BOOM_MAGNITUDES)
    hi = min((float(PUBLISHED["boom"][k]) + math.copysign(half_unit(PUBLISHED["boom"][k]), boom[k]["ours"]))
             / boom[k]["ours"] for k in BOOM_MAGNITUDES)
    assert 1.2 < lo < hi < 1.26  # one factor 1.215–1.252 fits all four to printed precision
    ours = boom["tip_qs_ss_m"]["ours"] / boom["theta_ss_deg"]["ours"]
    assert_allclose(ours, -0.34 / 0.20, rtol=5e-3)  # independent of M_Tss


def test_boom_with_handbook_modulus_reproduces_paper():
    """M_Tss of Eq 25 with E = 193 GPa (EI kept at Table 1's 84 N m²), through the generic thermal model."""
    base = P.validate(PRESETS["boom"])
    th = thermal_model(base)
    dT = 0.30 * S0 * th.tau / (8026.0 * 502.0 * 2.03e-4)
    M_Tss = 0.5 * math.pi * 193e9 * 1.69e-5 * 2.03e-4 * 9.53e-3**2 * dT
    assert_allclose(M_Tss / (th.c_M * dT), 1.2682, rtol=1e-4)  # 193 GPa / 152.18 GPa
    p = P.validate({"thermal.model": "generic", "thermal.L_char": 9.53e-3, "thermal.dT_ss": dT,
                    "thermal.M_Tss": M_Tss}, base=base)
    m = metrics.point_metrics(p, 600.0, 0.01)
    got = {"tip_qs_ss_m": m["tip_qs_m"], "tip_pp_m": m["tip_pp_m"], "theta_ss_deg": m["theta_ss_deg"],
           "jitter_pp_deg": m["jitter_pp_deg"]}
    for key in BOOM_MAGNITUDES:
        assert_allclose(got[key], float(PUBLISHED["boom"][key]), rtol=0.035, err_msg=key)
    assert within_print(got["tip_pp_m"], "0.05") and within_print(got["jitter_pp_deg"], "0.03")


def test_panel_gaps_are_the_steady_temperature_difference():
    base = P.validate(PRESETS["solar_panel"])
    S_fit = brentq(lambda S: thermal_model(P.validate({"thermal.S0": S}, base=base)).dT_steady(S) - 3.3,
                   1000.0, 1600.0, xtol=1e-6)
    assert_allclose(S_fit, 1303.3, atol=0.1)  # neither 1367 nor the older 1353 W/m²
    m = metrics.point_metrics(P.validate({"thermal.S0": S_fit}, base=base), 600.0, 0.01)
    got = {"tip_qs_ss_m": m["tip_qs_m"], "tip_pp_m": m["tip_pp_m"], "theta_ss_deg": m["theta_ss_deg"],
           "jitter_pp_deg": m["jitter_pp_deg"]}
    for key, value in got.items():
        assert within_print(value, PUBLISHED["solar_panel"][key]), (key, value)


def test_panel_time_constant_gap():
    base = P.validate(PRESETS["solar_panel"])
    th = thermal_model(P.validate({"thermal.c": 896.0}, base=base))
    assert within_print(th.tau, "1.99")
    f_fixed = 0.21373357612  # ours, unchanged by the thermal properties
    assert within_print(math.sqrt(1.99 * f_fixed), "0.65") and not within_print(math.sqrt(2.05 * f_fixed), "0.65")


def test_tau_tube_gap_is_the_radiation_term():
    R, h, rho, c, k, a, e, sigma = 9.53e-3, 2.03e-4, 8026.0, 502.0, 16.6, 0.30, 0.13, 5.670374419e-8
    radiation = 4 * sigma * e / (rho * c * h) * (a * S0 / (math.pi * sigma * e)) ** 0.75  # Eq 24, second term
    implied = 1 / 21.93 - 1 / 22.02  # the paper's τ_tube minus its own conduction-only τ (Eq 2)
    assert_allclose(radiation / implied, 9.39, rtol=2e-3)
    assert_allclose(radiation * (k / (rho * c * R**2) + radiation) ** -1, 0.0371, rtol=2e-3)


@pytest.mark.slow
def test_figures_written(tmp_path):
    """Figs 3–6 and 8–11: the two application runs and the two parameter studies (45 runs of 600 s)."""
    import matplotlib.image as mpimg

    figs = tmp_path / "figs"
    assert main(["paper", "--figures", str(figs)]) == 0
    names = sorted(p.name for p in figs.glob("*.png"))
    assert names == sorted(["fig3_boom_temperature.png", "fig4_boom_tip.png", "fig5_boom_attitude.png",
                            "fig6_inertia_ratio.png", "fig8_solar_panel_temperature.png",
                            "fig9_solar_panel_tip.png", "fig10_solar_panel_attitude.png",
                            "fig11_panel_length.png"])
    for name in names:
        img = mpimg.imread(figs / name)
        assert img.shape[0] > 300 and img.shape[1] > 500
        assert np.std(img[..., :3]) > 0.05  # not blank


def test_cli_rejects_bad_json_path(tmp_path, capsys):
    status = main(["paper", "--json", str(tmp_path / "missing" / "t.json"), "--no-figures"])
    err = capsys.readouterr().err
    assert status == 2 and "--json" in err and err.count("\n") == 1


def test_the_distributed_reading_gives_the_earlier_table():
    """``--damping distributed`` reads Eq 7 and 19 as printed: the boom rows this table held before ``modal`` became
    the presets' reading (docs/validation.md, "The damping reading"); the panel's do not depend on it."""
    before = {"tip_pp_m": 0.04015, "jitter_pp_deg": 0.02399, "T_TID_peak_Nm": 0.1235}
    runs = {name: paper.application_run(name, damping="distributed") for name in PUBLISHED}
    old = paper.paper_table(runs=runs)
    now = paper.paper_table(runs={name: paper.application_run(name) for name in PUBLISHED})
    for key, value in before.items():
        assert within_print(old["boom"][key]["ours"], str(value)), key
        assert not within_print(now["boom"][key]["ours"], str(value)), key
    for key, row in now["solar_panel"].items():
        assert row["ours"] == pytest.approx(old["solar_panel"][key]["ours"], rel=1e-12), key
