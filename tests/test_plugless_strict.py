"""Strict motor-off replay of every plugless row (issue 11: a coasting interval is exactly motor-off).

The replay here is written from Table I by hand (no drive, ledger or transcription code): the result's
node speeds, interval spring values and coasting flags define the motion — constant acceleration on an
interval, or, where the result says it coasts, the motor-off motion m̃ÿ = F_s(y) − m g − μ_C σ − μ_v ẏ
integrated by SciPy from the interval's first node (its end must meet the next node speed). The
energy of eq. (7) is integrated in time with the motor counted off only where |F_m| ≤ 1e-9 N, and must
agree with the reported net energy to 1e-3 relative. Without exact coasting the linear row's replay
costs 1.2 % more than it reports (the no-load current of intervals that coast only on average).
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from springocp.problem import load_problem
from springocp.workflows import spindle_cycle as sc

FILE = "problems/vanderspaa_2019_plugless.yaml"
N, ETA, ETA_B, KT, R, I0, MU_C, MU_V, P_OH, G = 157.0, 0.89, 0.87, 71.1e-3, 0.343, 0.538, 0.2, 0.05, 4.0, 9.81
J_REFL = 20.335425  # (306 + 519) kg mm² · 157²
PHASES = (("down", 1.85, -1.0), ("up", 0.85, 1.0))


def _spring(kind, values, k, y):
    if kind == "linear":  # balances the loaded arm at the bottom, the empty one at the top (section IV-D)
        return 1.85 * G + (0.85 * G - 1.85 * G) * y
    if kind == "none":
        return 0.0 * y
    return values[k] + 0.0 * y


def _power(f_motor, v, d):
    """Motor power n_s T_m ẏ and Joule power R I² at motor force F_m and velocity ẏ (eqs. 6, 7)."""
    c = np.where(f_motor * d > 0, ETA, 1 / ETA_B)
    torque = f_motor / (c * N)
    current = np.where(np.abs(f_motor) <= 1e-9, 0.0, I0 * np.sign(f_motor)) + torque / KT
    return N * torque * v, R * current**2


def strict_replay(arrays, kind, panels=16) -> dict:
    y = np.asarray(arrays["positions"])
    spring = np.asarray(arrays["spring_force"])
    tau = np.linspace(0.0, 1.0, panels + 1)
    simpson = np.ones(panels + 1)
    simpson[1:-1:2], simpson[2:-1:2] = 4.0, 2.0
    simpson /= 3 * panels
    motor = joule = time = 0.0
    mismatch = 0.0
    for name, m, d in PHASES:
        s = np.asarray(arrays[f"speed_{name}"])
        coast = np.asarray(arrays.get(f"coasting_{name}", np.zeros(y.size - 1))) > 0.5
        for k in range(y.size - 1):
            dy = y[k + 1] - y[k]
            if coast[k]:
                # motor off: z = ẏ²/2 along y (its rate is finite at rest), integrated from node k
                def rhs(yy, z, k=k, m=m, d=d):
                    v = np.sqrt(2 * max(z[0], 0.0))
                    return [(_spring(kind, spring, k, yy) - m * G - MU_C * d - MU_V * d * v) / (m + J_REFL)]

                sol = solve_ivp(rhs, (y[k], y[k + 1]), [s[k] ** 2 / 2], rtol=1e-12, atol=1e-14, method="DOP853",
                                dense_output=True)
                mismatch = max(mismatch, abs(np.sqrt(2 * max(sol.y[0, -1], 0.0)) - s[k + 1]))
                # t = ∫ dy/√(2z); from a rest end y = y_rest + (y_far − y_rest) u² keeps the integrand finite
                u, w = np.polynomial.legendre.leggauss(40)
                u, w = (u + 1) / 2, w / 2
                if k in (0, y.size - 2):
                    rest, far = (y[0], y[1]) if k == 0 else (y[-1], y[-2])
                    yy, jac = rest + (far - rest) * u**2, 2 * abs(far - rest) * u
                else:
                    yy, jac = y[k] + dy * u, dy * np.ones_like(u)
                z = np.maximum(sol.sol(yy)[0], 1e-300)
                time += w @ (jac / np.sqrt(2 * z))
                continue
            s_in, s_out = (s[k + 1], s[k]) if d < 0 else (s[k], s[k + 1])
            acc = (s[k + 1] ** 2 - s[k] ** 2) / (2 * dy)
            dt = 2 * dy / (s_in + s_out)
            v = d * (s_in + (s_out - s_in) * tau)
            y_start = y[k + 1] if d < 0 else y[k]
            pos = y_start + d * (s_in * tau * dt + 0.5 * (s_out - s_in) / dt * (tau * dt) ** 2)
            f_motor = (m + J_REFL) * acc + m * G + MU_C * d + MU_V * v - _spring(kind, spring, k, pos)
            p_motor, p_joule = _power(f_motor, v, d)
            motor += dt * (simpson @ p_motor)
            joule += dt * (simpson @ p_joule)
            time += dt
    return {"net_energy": motor + joule + P_OH * time, "cycle_time": time, "coast_mismatch": mismatch}


def _run(*sets, intervals=24, starts=2):
    problem = load_problem(FILE, [f"grid.intervals={intervals}", f"multistart.starts={starts}",
                                  "multistart.workers=1", *sets])
    return sc.run(problem)


ROWS = {  # Table II rows (quick grids): spring, sets, grid
    "linear": ("linear", ["spring=linear"], 50),
    "none": ("none", ["spring=none"], 50),
    "optimal (a) joint": ("optimal", [], 30),
    "optimal (a) reduced": ("optimal", ["formulation=reduced"], 30),
    "none (c)": ("none", ["spring=none", "limits.enabled=true"], 30),
}


@pytest.mark.slow
@pytest.mark.parametrize("row", list(ROWS))
def test_strict_replay_of_every_plugless_row_matches_the_reported_energy(row):
    kind, sets, intervals = ROWS[row]
    res = _run(*sets, intervals=intervals)
    assert res.success
    mine = strict_replay(res.arrays, kind)
    # the coasting intervals are the motor-off motion (RK4, 8 substeps: 8e-6 m/s at 15 m/s in row (a))
    assert mine["coast_mismatch"] < 1e-4
    assert res.metrics["net_energy"] == pytest.approx(mine["net_energy"], rel=1e-3)
    assert res.metrics["cycle_time"] == pytest.approx(mine["cycle_time"], rel=1e-3)
    # the workflow's own RK4 re-evaluation (strict motor-off) agrees as well
    assert res.metrics["rk4"]["net_energy"] == pytest.approx(mine["net_energy"], rel=1e-3)
    if kind != "optimal":  # the fixed springs coast over a third of the path (measured: 16-24 intervals)
        assert sum(res.arrays["coasting_down"]) + sum(res.arrays["coasting_up"]) >= 4


@pytest.mark.slow
# (it was an expected failure, 1.1e-2 relative, while the coasting re-solve was written; it agrees now)
def test_strict_replay_of_the_limited_optimal_row():
    res = _run("limits.enabled=true", intervals=50)
    assert res.metrics["net_energy"] == pytest.approx(strict_replay(res.arrays, "optimal")["net_energy"], rel=1e-3)


def test_replay_bites_when_coasting_is_hidden():
    """The same replay without the coasting flags (constant acceleration everywhere) sees the no-load
    current of the coasting intervals: the linear row costs ≥ 0.5 % more than reported."""
    res = _run("spring=linear")
    arrays = {k: v for k, v in res.arrays.items() if not k.startswith("coasting_")}
    hidden = strict_replay(arrays, "linear")
    assert hidden["net_energy"] > res.metrics["net_energy"] * 1.005
