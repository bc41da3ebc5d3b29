"""Option (b): the paper's parameterization (16 segments of ÿ/ẏ, RK4 at Δy, |ẏ| ≥ ε) and the
reproduction command."""

import json

import casadi as ca
import numpy as np
import pytest

from springocp.model.spindle import SpindleDrive
from springocp.problem import load_problem
from springocp.reproduce.vanderspaa_2019 import PAPER_TABLE2
from springocp.transcription.position import PaperTranscription
from springocp.workflows import spindle_cycle as sc

PAPER = PAPER_TABLE2


def test_speed_is_the_integral_of_the_rate_and_clipped_at_eps():
    tr = PaperTranscription(SpindleDrive(), step=0.01, eps=1e-3)
    g = ca.SX.sym("g", tr.segments + 1)
    u, speed, _, _ = tr._phase(g, True, -1.0)
    f = ca.Function("f", [g], [u, speed])
    sigma = np.linspace(0, 1, tr.segments + 1)
    u_val, s_val = (np.asarray(v).ravel() for v in f(4 * 2.0 * (1 - 2 * sigma)))
    np.testing.assert_allclose(u_val, 4 * 2.0 * tr.fine * (1 - tr.fine), atol=1e-12)  # u = 4 u_max σ(1 − σ)
    assert s_val.min() == pytest.approx(1e-3)


# Table I (SI, slider-side friction), written out: reflected inertia (306 + 519) kg mm² · 157² = 20.335425 kg
N, ETA, ETA_B, KT, R, I0, MU_C, MU_V, P_OH, G, J_REFL = (157.0, 0.89, 0.87, 71.1e-3, 0.343, 0.538, 0.2, 0.05, 4.0,
                                                          9.81, 20.335425)


def paper_energy_from_rates(arrays, segments=16, eps=1e-3, motor_off=1e-9) -> dict:
    """Table II measures of option (b) rebuilt from its decision variables alone (section IV-C, by hand):
    ÿ/ẏ = g piecewise linear over the segments in the distance σ travelled, |ẏ| = max(∫₀^σ g, ε),
    ÿ = σ(ẏ) g |ẏ|, the spring as returned at the fine positions; the integrals of eq. (7) by Simpson's
    rule in σ (RK4 of state-independent rates, the parameterization's own quadrature)."""
    y = np.asarray(arrays["positions"])
    sigma = y - y[0]
    h = sigma[1] - sigma[0]
    simpson = np.ones(sigma.size)
    simpson[1:-1:2], simpson[2:-1:2] = 4.0, 2.0
    simpson *= h / 3
    total = dict.fromkeys(("motor", "joule", "time"), 0.0)
    for key, m, d in (("rate_down", 1.85, -1.0), ("rate_up", 0.85, 1.0)):
        g = np.interp(sigma, np.linspace(0.0, sigma[-1], segments + 1), arrays[key])
        u = np.concatenate([[0.0], np.cumsum((g[1:] + g[:-1]) / 2 * h)])
        speed = np.maximum(u, eps)
        acc = d * g * speed
        f_motor = (m + J_REFL) * acc + m * G + MU_C * d + MU_V * d * speed
        if d < 0:  # the down motion starts at the top: position index i is y_0 + σ of the reversed path
            f_motor, speed = f_motor[::-1], speed[::-1]
        f_motor = f_motor - np.asarray(arrays["spring_force"])
        c = np.where(f_motor * d > 0, ETA, 1 / ETA_B)
        torque = f_motor / (c * N)
        current = np.where(np.abs(f_motor) <= motor_off, 0.0, I0 * np.sign(f_motor)) + torque / KT
        total["motor"] += simpson @ (d * N * torque)
        total["joule"] += simpson @ (R * current**2 / speed)
        total["time"] += simpson @ (1 / speed)
    return {"net_energy": total["motor"] + total["joule"] + P_OH * total["time"], "cycle_time": total["time"],
            "mechanical_loss": total["motor"] + 1.0 * G, "i2r_loss": total["joule"],
            "recovered_energy": -(total["motor"] + total["joule"])}


@pytest.mark.slow
def test_paper_parameterization_matches_a_reconstruction_from_its_variables():
    problem = load_problem("problems/vanderspaa_2019_plugless.yaml", [
        "transcription=paper", "paper.step=0.005", "multistart.starts=2", "multistart.workers=1",
        "solver.max_iter=200"])
    res = sc.run(problem)
    m = res.metrics
    assert res.success and res.formulation == "paper-parameterization"
    mine = paper_energy_from_rates(res.arrays)
    for key, value in mine.items():
        assert m[key] == pytest.approx(value, rel=1e-9, abs=1e-9), key
    # the feasible end point at a 5 mm step: the local optimum 7.82 J / 3.54 s (docs/vanderspaa_2019.md)
    assert m["net_energy"] == pytest.approx(7.82, abs=0.1) and m["cycle_time"] == pytest.approx(3.54, abs=0.1)
    assert m["net_energy"] < PAPER["none"]["net_energy"]


#: two-sided bands around the paper's Table II (docs/vanderspaa_2019.md: ours are below the paper's)
BANDS = {"net_energy": ("rel", 0.15), "cycle_time": ("rel", 0.06), "mechanical_loss": ("rel", 0.10),
         "i2r_loss": ("rel", 0.20), "recovered_energy": ("abs", 1.5)}


@pytest.mark.slow
def test_reproduce_quick_writes_table2_near_the_paper(tmp_path):
    from springocp.reproduce.vanderspaa_2019 import reproduce

    summary = reproduce(tmp_path, quick=True)
    assert summary["success"]
    rows = json.loads((tmp_path / "table2.json").read_text())["rows"]
    by = {r["row"]: r for r in rows}
    for label, paper_row in (("linear", "linear"), ("no spring", "none")):  # rows the paper prints
        for key, (kind, tol) in BANDS.items():
            paper = PAPER[paper_row][key]
            approx = pytest.approx(paper, rel=tol) if kind == "rel" else pytest.approx(paper, abs=tol)
            assert by[label]["ours"][key] == approx, (label, key)
    assert by["optimal (a) as printed, joint"]["ours"]["net_energy"] <= -0.06
    assert (by["optimal (c) limits, joint"]["ours"]["net_energy"] < by["linear (c) limits"]["ours"]["net_energy"]
            < by["no spring (c) limits"]["ours"]["net_energy"])
    checks = {c["row"]: c for c in json.loads((tmp_path / "ledger.json").read_text())["rows"]}
    for r in rows:
        if r["rk4"] is None:  # the paper's parameterization: its own RK4 is its ledger
            continue
        for key in ("net_energy", "cycle_time"):  # independent RK4 re-evaluation at 1 mm (quick: 24 intervals)
            assert r["rk4"][key] == pytest.approx(r["ours"][key], rel=0.01), (r["row"], key)
        # work-energy balance of a rest-to-rest cycle: the mechanical loss is friction + transmission loss
        assert checks[r["row"]]["mech_minus_(transmission_plus_friction)"] == pytest.approx(0.0, abs=1e-9)
    for name in ("table2.md", "fig4_ankle.md", "fig4_losses.png", "fig6_springs.png", "fig7_trajectory_c_limits.png"):
        assert (tmp_path / name).exists()
