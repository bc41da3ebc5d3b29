"""Output files a designer uses: per-joint figures with units, the spring CSV and its spool realization,
the stick-figure animation and strobe picture (issue 10 item 6).

Each check compares against something computed here, not by the code under test: the spring CSV
against the spring basis evaluated at the CSV's q and a central finite difference; the spool file against
a quadrature written out below (s = s₀ + n ∫ r_s dq, τ = ∓ n k s r_s) and against the hand-derived spool of
an affine profile; the GIF's frames counted by Pillow.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from springocp import solve_problem
from springocp.analysis.realization import realize_spring, spool_for
from springocp.model.springs import make_spring_basis
from springocp.problem import validate_problem
from springocp.report.exports import read_csv

ROOT = Path(__file__).resolve().parents[1]


def two_joint_problem() -> dict:
    """A revolute shoulder (gravity acts on it) and a prismatic slide, moved rest to rest along a fixed
    trajectory: the springs are the closed form, no NLP (fast)."""
    return {
        "kind": "multibody_trajectory", "name": "shoulder_slide", "horizon": 1.0,
        "robot": {"gravity": [0, 0, -9.81], "chain": {
            "joints": [
                {"name": "shoulder", "type": "revolute", "axis": [0, 1, 0],
                 "body": {"mass": 1.0, "com": [0.25, 0, 0], "inertia": [0.001, 0.02, 0.02]}},
                {"name": "slide", "type": "prismatic", "axis": [1, 0, 0], "placement": {"xyz": [0.5, 0, 0]},
                 "body": {"mass": 0.5, "com": [0.05, 0, 0], "inertia": [0.001, 0.001, 0.001]}}],
            "frames": [{"name": "tip", "parent": "slide", "placement": {"xyz": [0.1, 0, 0]}}]}},
        "trajectory": {"intervals": 8, "quadrature_points": 3, "fixed": True},
        "springs": [{"joint": "shoulder", "type": "hermite", "intervals": 4, "range": [-0.2, 1.2]},
                    {"joint": "slide", "type": "linear", "range": [-0.05, 0.25]}],
        "constraints": {"initial_state": {"q": [0.0, 0.0], "qd": [0.0, 0.0]},
                        "final_state": {"q": [1.0, 0.2], "qd": [0.0, 0.0]}},
        "formulation": "reduced",
    }


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    result = solve_problem(validate_problem(two_joint_problem()))
    assert result.success
    out = tmp_path_factory.mktemp("outputs")
    result.write(out)
    return result, out


def _spool_comments(path: Path) -> list[dict]:
    """k, s₀, n and the winding of each spool, read from the file's comment lines."""
    spools = []
    for line in path.read_text().splitlines():
        m = re.match(r"# spool (\d) .*k = ([-+.\deE]+) N/m[^,]*, pretension s0 = ([-+.\deE]+) m, "
                     r"ratio n = ([-+.\deE]+), stretches as q (increases|decreases)", line)
        if m:
            spools.append({"k": float(m[2]), "s0": float(m[3]), "n": float(m[4]),
                           "direction": 1 if m[5] == "increases" else -1})
    return spools


def _quadrature_torque(q, r, k, s0, n, direction) -> np.ndarray:
    """τ on the joint from a spool's radius samples: s by the trapezoidal rule from the unstretched end."""
    steps = 0.5 * (r[1:] + r[:-1]) * np.diff(q)
    if direction > 0:
        wound = np.concatenate([[0.0], np.cumsum(steps)])
    else:
        wound = np.concatenate([np.cumsum(steps[::-1])[::-1], [0.0]])
    return -direction * n * k * (s0 + n * wound) * r


# --- the files ----------------------------------------------------------------------------------------------
def test_result_lists_the_output_files(written):
    result, out = written
    files = json.loads((out / "result.json").read_text())["files"]
    for name in ("trajectory.csv", "spring_shoulder.csv", "spring_shoulder_spool.csv", "spring_slide.csv",
                 "spring_slide_spool.csv", "motion.gif"):
        assert name in files and (out / name).is_file()
    figures = json.loads((out / "result.json").read_text())["figures"]
    assert {"motion_strobe.png", "spring_spools.png", "joint_torques.png"} <= set(figures)
    assert (out / "motion_strobe.png").stat().st_size > 1000


def test_spring_csv_is_the_spring_model(written):
    """torque = Ψ(q)ᵀp of a basis built here from the reported range and parameters; stiffness = −dτ/dq
    by central differences of that basis (h = 1e-6), not its derivative."""
    result, out = written
    for name, kind, unit in (("shoulder", "hermite", "N m"), ("slide", "linear", "N")):
        spec = result.details["springs"][name]
        basis = make_spring_basis(kind, *spec["range"], intervals=4 if kind == "hermite" else None)
        p = np.asarray(spec["parameters"])
        text = (out / f"spring_{name}.csv").read_text()
        assert f"spring on joint {name}" in text and f"torque [{unit}]" in text
        cols = read_csv(out / f"spring_{name}.csv")
        q = cols["q"]
        assert q[0] == pytest.approx(spec["range"][0]) and q[-1] == pytest.approx(spec["range"][1])
        expected = basis.evaluate(q) @ p
        scale = np.abs(expected).max()
        np.testing.assert_allclose(cols["torque"], expected, atol=1e-10 * scale)
        h = 1e-6
        inner = (q > q[0] + h) & (q < q[-1] - h)
        fd = -(basis.evaluate(q[inner] + h) @ p - basis.evaluate(q[inner] - h) @ p) / (2 * h)
        np.testing.assert_allclose(cols["stiffness"][inner], fd, atol=1e-6 * max(np.abs(fd).max(), 1.0))


def test_spool_file_reproduces_the_spring(written):
    """The torque re-evaluated here from the file's radii by its own quadrature equals the designed one
    within the error the result reports, and that error is below 1e-5."""
    result, out = written
    for name in ("shoulder", "slide"):
        path = out / f"spring_{name}_spool.csv"
        cols, spools = read_csv(path), _spool_comments(path)
        assert spools, "no spool parameters in the comments"
        total = sum(_quadrature_torque(cols["q"], cols[f"radius_{i}"], sp["k"], sp["s0"], sp["n"], sp["direction"])
                    for i, sp in enumerate(spools, start=1))
        designed = cols["torque_designed"]
        error = np.abs(total - designed).max() / np.abs(designed).max()
        reported = result.metrics["spring_realization"][name]["relative_error"]
        assert error <= reported * (1 + 1e-3) + 1e-12
        assert reported < 1e-5
        for i in range(1, len(spools) + 1):
            assert np.all(cols[f"radius_{i}"] > 0)
        # the designed column is the spring of the CSV (same model) on the visited range
        spec = result.details["springs"][name]
        basis = make_spring_basis("hermite" if name == "shoulder" else "linear", *spec["range"],
                                  intervals=4 if name == "shoulder" else None)
        np.testing.assert_allclose(designed, basis.evaluate(cols["q"]) @ np.asarray(spec["parameters"]),
                                   atol=1e-9 * np.abs(designed).max())
    assert result.metrics["realization_error"] == [result.metrics["spring_realization"][n]["relative_error"]
                                                   for n in ("shoulder", "slide")]


def test_gif_frames_and_strobe(written):
    from PIL import Image

    from springocp.workflows.multibody_trajectory import ANIMATION_FRAMES

    _, out = written
    with Image.open(out / "motion.gif") as gif:
        assert gif.n_frames == ANIMATION_FRAMES == 40
    with Image.open(out / "motion_strobe.png") as png:
        assert png.size[0] > 200


# --- the realization on an analytic profile -------------------------------------------------------------------
def test_affine_profile_is_a_circular_pulley():
    """τ_c = a q + c (a, c > 0) from a linear spring k: a constant arm ρ = √(a/k) with s = s₀ + ρ (q − q_a)
    gives k s ρ = k ρ² (q − q_a) + k ρ s₀, so s₀ = c/(k ρ) (by hand). The construction returns that pulley."""
    a, c, k = 3.0, 10.0, 1000.0
    q = np.linspace(0.0, 2.0, 501)
    rho = np.sqrt(a / k)
    sp = spool_for(q, a * q + c, direction=1, stiffness=k, pretension=c / (k * rho))
    np.testing.assert_allclose(sp.radius, rho, rtol=1e-12)
    np.testing.assert_allclose(sp.elongation, c / (k * rho) + rho * q, rtol=1e-12)
    np.testing.assert_allclose(sp.torque, -(a * q + c), rtol=1e-12)  # direction +1 pulls back


def test_affine_profile_default_spool_matches_the_hand_formula():
    """w = a q + c > 0, realized with the default k, s₀, n: direction −1 (it pushes towards larger q), and
    r_s = w / (n k s), s² = s₀² + (2/k)[c (q_b − q) + a (q_b² − q²)/2] by hand; the torque re-evaluated from
    r_s by the quadrature here reproduces w within 1e-6 (stated tolerance for 2001 points)."""
    a, c = 5.0, 4.0
    q = np.linspace(-0.5, 1.5, 2001)
    w = a * q + c
    real = realize_spring(q, w, "j")
    assert real.mode == "single"
    (sp,) = real.spools
    assert sp.direction == -1
    n, k, s0 = sp.ratio, sp.stiffness, sp.pretension
    assert n == pytest.approx(1.5 * np.pi / 2.0)
    b = q[-1]
    s = np.sqrt(s0**2 + (2 / k) * (c * (b - q) + a * (b**2 - q**2) / 2))
    np.testing.assert_allclose(sp.radius, w / (n * k * s), rtol=1e-9)
    assert sp.radius.max() == pytest.approx(0.05)  # the default largest spool arm
    assert s.max() / s0 == pytest.approx(2.0)  # the default stretch ratio
    realized = _quadrature_torque(q, sp.radius, k, s0, n, sp.direction)
    assert np.abs(realized - w).max() / np.abs(w).max() < 1e-6
    assert real.error() < 1e-6


def test_a_torque_changing_sign_needs_two_spools():
    """w = sin(3q) changes sign: one cable cannot push, so an antagonistic pair (main + constant counter
    spool); both arms positive, their torques of opposite signs, the sum w within 1e-5."""
    q = np.linspace(-1.0, 1.0, 2001)
    w = 2.0 * np.sin(3 * q)
    real = realize_spring(q, w, "j")
    assert real.mode == "antagonistic" and len(real.spools) == 2
    main, counter = real.spools
    assert np.all(main.radius > 0) and np.all(counter.radius > 0)
    assert np.all(np.sign(main.torque) == -np.sign(counter.torque))
    np.testing.assert_allclose(counter.torque, counter.torque[0], rtol=1e-9)  # a constant-torque spool
    total = sum(_quadrature_torque(q, sp.radius, sp.stiffness, sp.pretension, sp.ratio, sp.direction)
                for sp in real.spools)
    assert np.abs(total - w).max() / 2.0 < 1e-5
    with pytest.raises(ValueError, match="only pulls"):
        spool_for(q, w)


# --- figures -------------------------------------------------------------------------------------------------
def _labelled_panels(fig) -> list[str]:
    return [ax.get_ylabel() for ax in fig.axes if ax.get_visible() and ax.get_ylabel()]


def test_six_dof_figures_have_six_panels_with_units():
    """The UR5 (URDF, six revolute joints): one panel per joint in each time figure, y labels with units."""
    import matplotlib.pyplot as plt

    from springocp.workflows import multibody_trajectory as mt

    problem = validate_problem({"kind": "multibody_trajectory", "name": "ur5",
                                "robot": {"urdf": str(ROOT / "tests" / "data" / "urdf" / "ur5_robot.urdf")},
                                "horizon": 1.0})
    robot = mt.build_robot(problem)
    t = np.linspace(0, 1, 21)
    rng = np.random.default_rng(0)
    arrays = {key: rng.standard_normal((t.size, 6)) for key in ("q", "qd", "u", "u0", "w")}
    arrays["t"] = t
    figs = mt._figures(problem, robot, [], arrays)
    for name, symbol, unit in (("joint_positions.png", "q", "[rad]"), ("joint_velocities.png", "q̇", "[rad/s]"),
                               ("joint_torques.png", "torque", "[N m]")):
        fig = figs[name]()
        labels = _labelled_panels(fig)
        assert len(labels) == 6, name
        assert all(label == f"{symbol} {unit}" for label in labels), labels
        if name == "joint_torques.png":  # u solid, u₀ dashed in every panel
            for ax in [a for a in fig.axes if a.get_visible()]:
                assert [line.get_linestyle() for line in ax.get_lines()][:2] == ["-", "--"]
        plt.close(fig)


def test_prismatic_units_and_spring_panels(written):
    import matplotlib.pyplot as plt

    result, _ = written
    from springocp.workflows import multibody_trajectory as mt

    problem = validate_problem(two_joint_problem())
    robot = mt.build_robot(problem)
    springs = mt.build_springs(problem, robot)
    figs = mt._figures(problem, robot, springs, result.arrays)
    fig = figs["joint_torques.png"]()
    assert _labelled_panels(fig) == ["torque [N m]", "torque [N]"]
    plt.close(fig)
    fig = figs["spring_profiles.png"]()
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert [ax.get_xlabel() for ax in visible] == ["q [rad]", "q [m]"]
    assert [ax.get_ylabel() for ax in visible] == ["spring torque w [N m]", "spring torque w [N]"]
    plt.close(fig)


def test_time_series_figure_keeps_its_callers():
    """The positional signature of the system workflow's calls: one axis, a legend (≤ 4 columns)."""
    import matplotlib.pyplot as plt

    from springocp.report.figures import time_series_figure

    t = np.linspace(0, 1, 11)
    fig = time_series_figure(t, np.column_stack([t, 2 * t]), ["a", "b"], "velocity [rad/s]", "title")
    assert len(fig.axes) == 1 and fig.axes[0].get_legend() is not None
    plt.close(fig)
    fig = time_series_figure(t, np.tile(t, (6, 1)).T, list("abcdef"), "λ", "costates", panels=True, units="1")
    assert len(_labelled_panels(fig)) == 6
    plt.close(fig)


def test_gait_spring_files(tmp_path):
    """The ankle's files from a characteristic given here (the gait analysis itself is tests/test_ankle.py):
    the CSV holds it and its central-difference stiffness, the spool file reproduces it within 1e-5."""
    from types import SimpleNamespace

    from springocp.workflows.gait_spring import spring_exports

    q = np.linspace(-0.35, 0.17, 801)
    w = 1.5 * np.tanh(8 * q) - 0.2  # changes sign: an antagonistic pair
    summary, exports = spring_exports(SimpleNamespace(data=SimpleNamespace(joint="ankle")),
                                      {"grid": q, "smoothed": w, "characteristic": w})
    for name, write in exports.items():
        write(tmp_path / name)
    cols = read_csv(tmp_path / "spring_ankle.csv")
    np.testing.assert_allclose(cols["torque"], w, rtol=1e-11, atol=1e-12)
    inner = slice(1, -1)
    fd = -(w[2:] - w[:-2]) / (q[2:] - q[:-2])
    np.testing.assert_allclose(cols["stiffness"][inner], fd, rtol=1e-9, atol=1e-12)
    assert "N m/kg" in (tmp_path / "spring_ankle.csv").read_text()
    path = tmp_path / "spring_ankle_spool.csv"
    spool_cols, spools = read_csv(path), _spool_comments(path)
    assert summary["mode"] == "antagonistic" and len(spools) == 2
    total = sum(_quadrature_torque(spool_cols["q"], spool_cols[f"radius_{i}"], sp["k"], sp["s0"], sp["n"],
                                   sp["direction"]) for i, sp in enumerate(spools, start=1))
    expected = np.interp(spool_cols["q"], q, w)
    error = np.abs(total - expected).max() / np.abs(expected).max()
    assert error <= summary["relative_error"] * (1 + 1e-3) + 1e-12 and summary["relative_error"] < 1e-5
