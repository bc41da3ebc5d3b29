"""Option (b): the paper's parameterization (16 segments of ÿ/ẏ, RK4 at Δy, |ẏ| ≥ ε) and the
reproduction command."""

import json

import casadi as ca
import numpy as np
import pytest

from springocp.model.spindle import SpindleDrive
from springocp.problem import load_problem
from springocp.transcription.position import PaperTranscription
from springocp.workflows import spindle_cycle as sc


def test_speed_is_the_integral_of_the_rate_and_clipped_at_eps():
    tr = PaperTranscription(SpindleDrive(), step=0.01, eps=1e-3)
    g = ca.SX.sym("g", tr.segments + 1)
    u, speed, _, _ = tr._phase(g, True, -1.0)
    f = ca.Function("f", [g], [u, speed])
    sigma = np.linspace(0, 1, tr.segments + 1)
    u_val, s_val = (np.asarray(v).ravel() for v in f(4 * 2.0 * (1 - 2 * sigma)))
    np.testing.assert_allclose(u_val, 4 * 2.0 * tr.fine * (1 - tr.fine), atol=1e-12)  # u = 4 u_max σ(1 − σ)
    assert s_val.min() == pytest.approx(1e-3)


@pytest.mark.slow
def test_paper_parameterization_solves_and_its_ledger_adds_up():
    problem = load_problem("problems/vanderspaa_2019_plugless.yaml", [
        "transcription=paper", "paper.step=0.005", "multistart.starts=2", "multistart.workers=1",
        "solver.max_iter=200"])
    res = sc.run(problem)
    m = res.metrics
    assert res.success and res.formulation == "paper-parameterization"
    assert m["net_energy"] == pytest.approx(m["overhead_energy"] - m["recovered_energy"], abs=1e-9)
    assert m["recovered_energy"] == pytest.approx(9.81 - m["mechanical_loss"] - m["i2r_loss"], abs=1e-9)
    assert m["net_energy"] < 20.36  # better than the paper's no-spring row at least
    assert 0.1 < m["cycle_time"] < 10


@pytest.mark.slow
def test_reproduce_quick_writes_table2_and_a_ledger_that_adds_up(tmp_path):
    from springocp.reproduce.vanderspaa_2019 import reproduce

    summary = reproduce(tmp_path, quick=True)
    assert summary["success"]
    rows = json.loads((tmp_path / "table2.json").read_text())["rows"]
    by = {r["row"]: r for r in rows}
    assert by["linear"]["ours"]["net_energy"] <= 14.78 and by["no spring"]["ours"]["net_energy"] <= 20.36
    assert by["optimal (a) as printed, joint"]["ours"]["net_energy"] <= -0.06
    assert (by["optimal (c) limits, joint"]["ours"]["net_energy"] < by["linear (c) limits"]["ours"]["net_energy"]
            < by["no spring (c) limits"]["ours"]["net_energy"])
    for c in json.loads((tmp_path / "ledger.json").read_text())["rows"]:
        assert c["recovered_plus_mech_plus_i2r"] == pytest.approx(9.81, abs=1e-9)
    for name in ("table2.md", "fig4_ankle.md", "fig4_losses.png", "fig6_springs.png", "fig7_trajectory_c_limits.png"):
        assert (tmp_path / name).exists()
