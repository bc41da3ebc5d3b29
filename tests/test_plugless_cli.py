"""CLI of the van der Spaa problems: solve writes result.json; a broken file exits 2 naming the key."""

import json

import pytest

from springocp.cli import main


def test_ankle_solve_writes_result(tmp_path):
    out = tmp_path / "ankle"
    code = main(["solve", "problems/vanderspaa_2019_ankle.yaml", "--out", str(out), "--no-figures",
                 "--set", "processing.samples=20000", "--set", "springs.polynomial_orders=[1, 6, 20]"])
    assert code == 0
    data = json.loads((out / "result.json").read_text())
    assert data["status"] == "analytic" and data["success"] and data["formulation"] == "analytic"
    assert 0.09 < data["metrics"]["analytic_loss_fraction"] < 0.11


def test_plugless_solve_writes_result_and_figure(tmp_path):
    out = tmp_path / "plugless"
    code = main(["solve", "problems/vanderspaa_2019_plugless.yaml", "--out", str(out),
                 "--set", "spring=linear", "--set", "grid.intervals=20", "--set", "multistart.starts=1"])
    assert code == 0
    data = json.loads((out / "result.json").read_text())
    assert data["success"] and data["formulation"] == "fixed-linear"
    assert data["metrics"]["net_energy"] == pytest.approx(14.78, rel=0.15)  # paper, Table II (ours: 13.2 J)
    assert (out / "fig7_trajectory.png").exists()


def test_broken_file_exits_2_naming_the_key(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("kind: spindle_cycle\ngrid:\n  intervals: 2\n")
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "grid.intervals" in err[0]
    bad.write_text("kind: gait_spring\nprocessing:\n  eps: -1\n")
    assert main(["solve", str(bad), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "processing.eps" in err[0]
    assert main(["check", "problems/vanderspaa_2019_plugless.yaml", "--set", "spring=coil"]) == 2
    assert "spring" in capsys.readouterr().err
