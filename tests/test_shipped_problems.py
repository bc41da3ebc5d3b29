"""Every shipped problem file validates (what `springocp check` does), and its comments say what it chose."""

from pathlib import Path

import pytest

from springocp.problem import load_problem

PROBLEMS = sorted((Path(__file__).resolve().parents[1] / "problems").glob("*.yaml"))


def test_there_are_problem_files():
    assert len(PROBLEMS) >= 12


@pytest.mark.parametrize("path", PROBLEMS, ids=[p.stem for p in PROBLEMS])
def test_problem_file_validates(path):
    problem = load_problem(path)
    assert problem.name == path.stem
    assert path.read_text().lstrip().startswith("#")  # a header comment documents the file
