"""Issue 22: a URDF is untrusted input (defect 6), mimic joints (defect 15), check runs the stops' IK (defect 13).

Every broken URDF is a keyed one-line error (exit 2) from ``springocp check`` naming the link or joint,
with nothing of urdfdom's own stderr printed (``capfd`` sees file descriptor 2, where urdfdom writes).
"""

import re
from pathlib import Path

import numpy as np
import pytest

from springocp.cli import main
from springocp.model.robot import Robot
from springocp.model.urdf_checks import MAX_BYTES, MAX_LINKS, UrdfError, read_urdf

ROOT = Path(__file__).resolve().parents[1]
TWO_LINK = ROOT / "problems" / "robots" / "two_link_planar.urdf"
UR5 = ROOT / "problems" / "robots" / "ur5_robot.urdf"
PANDA = ROOT / "tests" / "data" / "urdf" / "panda.urdf"
FOREARM_INERTIAL = """    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0133333" iyz="0" izz="0.0133333"/>
    </inertial>"""
ELBOW_LIMIT = '<limit lower="-2.6" upper="2.6" effort="30" velocity="10"/>'

#: (name, (old, new) replacements in two_link_planar.urdf, words the message must contain)
BROKEN = [
    ("nan_mass", [('<mass value="1.0"/>', '<mass value="nan"/>')], ["link 'forearm'", "mass 'nan'"]),
    ("inf_mass", [('<mass value="1.0"/>', '<mass value="inf"/>')], ["link 'forearm'", "mass 'inf'"]),
    ("negative_mass", [('<mass value="1.0"/>', '<mass value="-1.0"/>')], ["link 'forearm'", "mass '-1.0'"]),
    ("nan_inertia", [('ixx="0.0002"', 'ixx="nan"')], ["link 'forearm'", "ixx 'nan'"]),
    ("not_positive_definite", [('ixx="0.0002"', 'ixx="-0.0002"')], ["link 'forearm'", "not positive definite"]),
    ("triangle_inequality", [('ixx="0.0002" ixy="0" ixz="0" iyy="0.0133333"',
                              'ixx="0.0002" ixy="0" ixz="0" iyy="0.001"')], ["link 'forearm'", "triangle"]),
    ("missing_inertial", [(FOREARM_INERTIAL, "")], ["link 'forearm'", "no <inertial>", "'elbow'"]),
    ("floating_joint", [('name="elbow" type="revolute"', 'name="elbow" type="floating"')],
     ["joint 'elbow' has type floating"]),
    ("planar_joint", [('name="elbow" type="revolute"', 'name="elbow" type="planar"')],
     ["joint 'elbow' has type planar"]),
    ("cycle", [('<parent link="upper_arm"/>', '<parent link="hand"/>')], ["cycle", "'elbow'", "'hand_joint'"]),
    ("two_parents", [('<child link="hand"/>', '<child link="upper_arm"/>')], ["link 'upper_arm' has two parents"]),
    ("unknown_child", [('<child link="hand"/>', '<child link="palm"/>')], ["joint 'hand_joint'", "'palm'"]),
    ("non_numeric_limit", [('lower="-2.6"', 'lower="abc"')], ["joint 'elbow'", "lower 'abc'"]),
    ("nan_limit", [('upper="2.6"', 'upper="nan"')], ["joint 'elbow'", "upper 'nan'"]),
    ("lower_above_upper", [('lower="-2.6"', 'lower="3.0"')], ["joint 'elbow'", "lower 3 is above upper 2.6"]),
    ("missing_limit", [(ELBOW_LIMIT, "")], ["joint 'elbow'", "needs <limit"]),
    ("nan_origin", [('<origin xyz="0.5 0 0"', '<origin xyz="nan 0 0"')], ["joint 'elbow'", "origin xyz"]),
    ("inf_rpy", [('<origin xyz="0.4 0 0" rpy="0 0 0"/>', '<origin xyz="0.4 0 0" rpy="0 inf 0"/>')],
     ["joint 'hand_joint'", "origin rpy"]),
    ("nan_axis", [(f'<axis xyz="0 0 1"/>\n    {ELBOW_LIMIT}', f'<axis xyz="0 nan 1"/>\n    {ELBOW_LIMIT}')],
     ["joint 'elbow'", "axis xyz"]),
    ("zero_axis", [(f'<axis xyz="0 0 1"/>\n    {ELBOW_LIMIT}', f'<axis xyz="0 0 0"/>\n    {ELBOW_LIMIT}')],
     ["joint 'elbow'", "axis xyz is zero"]),
    ("not_xml", [("</robot>", "</robt>")], ["not valid XML", "line"]),
    ("entity", [('<?xml version="1.0"?>', '<?xml version="1.0"?>\n<!DOCTYPE robot [<!ENTITY a "aaaa">]>')],
     ["DOCTYPE or ENTITY"]),
    ("bad_visual", [('<link name="hand"/>', '<link name="hand"><visual><geometry><box size="abc"/></geometry>'
                                            '</visual></link>')], ["Pinocchio's URDF parser", "hand"]),
    ("mimic_unknown", [('<limit lower="-2.6"', '<mimic joint="wrist"/>\n    <limit lower="-2.6"')],
     ["joint 'elbow'", "'wrist'"]),
]


def _variant(tmp_path: Path, source: Path, replacements) -> Path:
    text = source.read_text()
    for old, new in replacements:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "robot.urdf"
    path.write_text(text)
    return path


def _problem(tmp_path: Path, shipped: str, urdf: Path | None = None, edits=()) -> Path:
    """A copy of a shipped problem file with its URDF replaced (absolute path) and text edits."""
    text = (ROOT / "problems" / shipped).read_text()
    if urdf is not None:
        text = re.sub(r"urdf: robots/\S+?\.urdf", f"urdf: {urdf}", text)
    text = text.replace("urdf: robots/", f"urdf: {ROOT / 'problems' / 'robots'}/")
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / shipped
    path.write_text(text)
    return path


def _refused(capfd, argv) -> str:
    """Exit 2 and exactly one line on stderr (no urdfdom output, no traceback): that line."""
    code = main(argv)
    err = capfd.readouterr().err.strip()
    assert code == 2, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


@pytest.mark.parametrize("name, replacements, words", BROKEN, ids=[b[0] for b in BROKEN])
def test_broken_urdf_is_a_keyed_error(name, replacements, words, tmp_path, capfd):
    path = _problem(tmp_path, "two_link_sea_throw.yaml", _variant(tmp_path, TWO_LINK, replacements))
    err = _refused(capfd, ["check", str(path)])
    assert err.startswith("springocp: robot.urdf: "), err
    for word in words:
        assert word in err, err


@pytest.mark.parametrize("replacements, words", [
    ([('<mass value="2.275"/>', '<mass value="nan"/>')], ["link 'forearm_link'", "mass 'nan'"]),
    ([('ixx="0.049443313556"', 'ixx="-1"')], ["link 'forearm_link'", "not positive definite"]),
], ids=["nan_mass", "not_positive_definite"])
def test_broken_urdf_under_hermite_time(replacements, words, tmp_path, capfd):
    """The multibody_trajectory kind reads the URDF the same way (the UR5 pick-and-place)."""
    path = _problem(tmp_path, "ur5_pick_and_place.yaml", _variant(tmp_path, UR5, replacements))
    err = _refused(capfd, ["check", str(path)])
    assert err.startswith("springocp: robot.urdf: ") and all(w in err for w in words), err


def test_size_and_encoding_limits(tmp_path):
    text = TWO_LINK.read_text()
    big = tmp_path / "big.urdf"
    big.write_text(text.replace("<robot", "<!--" + "x" * MAX_BYTES + "-->\n<robot", 1))
    with pytest.raises(UrdfError, match="4 MiB"):
        read_urdf(big)
    latin = tmp_path / "latin.urdf"
    latin.write_bytes(text.replace("Licence", "Licence \xe9").encode("latin-1"))
    with pytest.raises(UrdfError, match="not UTF-8: byte 0xe9 at line 5"):
        read_urdf(latin)


def test_billion_laughs_is_refused_before_expansion(tmp_path):
    lol = "".join(f'<!ENTITY l{k} "{f"&l{k - 1};" * 10}">' for k in range(1, 10))
    path = tmp_path / "lol.urdf"
    path.write_text(f'<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY l0 "lol">{lol}]><robot name="&l9;"/>')
    with pytest.raises(UrdfError, match="DOCTYPE or ENTITY"):
        read_urdf(path)


@pytest.mark.parametrize("path", sorted((ROOT / "problems" / "robots").glob("*.urdf"))
                         + sorted((ROOT / "tests" / "data" / "urdf").glob("*.urdf")), ids=lambda p: p.name)
def test_shipped_and_vendored_urdfs_are_accepted_silently(path, capfd):
    robot = Robot.from_urdf(path)
    assert robot.nq >= 2
    assert capfd.readouterr().err == ""


def test_mimic_joint_is_locked_at_its_reference_and_reported(tmp_path, capfd):
    """Panda's second finger mimics the first: removed (not a free joint), at offset + multiplier · 0."""
    robot = Robot.from_urdf(PANDA)
    assert "panda_finger_joint2" not in robot.joint_names and "panda_finger_joint1" in robot.joint_names
    assert robot.nq == 8 and robot.mimic_locked == {"panda_finger_joint2": 0.0}
    assert "locked at 0" in robot.notes[0] and "mimics 'panda_finger_joint1'" in robot.notes[0]
    # a multiplier and an offset: the finger sits at 0.03 m along its axis (0, -1, 0) from its origin
    path = _variant(tmp_path, PANDA, [('<mimic joint="panda_finger_joint1"/>',
                                       '<mimic joint="panda_finger_joint1" multiplier="-1" offset="0.03"/>')])
    shifted = Robot.from_urdf(path)
    assert shifted.mimic_locked == {"panda_finger_joint2": pytest.approx(0.03)}
    q = np.zeros(shifted.nq)
    R, p_hand = (np.asarray(x) for x in shifted.frame_placement("panda_hand")(q))
    _, p_finger = (np.asarray(x) for x in shifted.frame_placement("panda_rightfinger")(q))
    np.testing.assert_allclose(R.T @ (p_finger - p_hand).ravel(), [0.0, -0.03, 0.0584], atol=1e-12)
    # springocp check shows the note
    problem = tmp_path / "panda.yaml"
    problem.write_text(f"""kind: system
robot: {{urdf: {PANDA}}}
actuation:
  - {{joint: panda_joint1, actuator: {{model: torque_source, torque_max: 10.0}}}}
phases:
  - duration: {{final_time: 0.5}}
cost:
  - {{term: final_frame_speed, frame: panda_hand}}
""")
    assert main(["check", str(problem)]) == 0
    err = capfd.readouterr().err
    assert "warning: robot.urdf: joint 'panda_finger_joint2' mimics 'panda_finger_joint1'" in err, err


def test_payload_default_frame_exists_on_urdf_and_chain_robots(urdf_dir):
    """Defect 14: a payload on a joint rides its body: the child link's frame of a URDF robot."""
    assert Robot.from_urdf(TWO_LINK).joint_body_frame("elbow") == "forearm"
    assert Robot.from_urdf(UR5).joint_body_frame("shoulder_pan_joint") == "shoulder_link"
    from springocp.model.system import link_robot

    assert link_robot(0.1).joint_body_frame("link_joint") == "link_joint_body"


@pytest.mark.parametrize("shipped, edits, key", [
    ("arm_3dof_waypoints.yaml", [("[0.60, 0.80, 0.40]", "[2.60, 0.80, 0.40]")], "constraints.frame_stops[1].position"),
    ("ur5_springs_electrical.yaml", [("position: [0.30, 0.50, 0.40]", "position: [0.30, 2.50, 0.40]")],
     "constraints.frame_stops[1].position"),
], ids=["arm_3dof", "ur5_system_hermite"])
def test_check_refuses_an_unreachable_stop(shipped, edits, key, tmp_path, capfd):
    path = _problem(tmp_path, shipped, edits=edits)
    err = _refused(capfd, ["check", str(path)])
    assert err.startswith(f"springocp: {key}: unreachable"), err
    distance = float(re.search(r"the closest position found is ([0-9.]+) m away", err).group(1))
    assert distance > 0.5, err


@pytest.mark.parametrize("shipped", ["arm_3dof_waypoints.yaml", "schmit_okada_2013_3dof.yaml",
                                     "ur5_pick_and_place.yaml", "ur5_springs_electrical.yaml"])
def test_check_passes_the_shipped_reachable_stops(shipped, capfd):
    assert main(["check", str(ROOT / "problems" / shipped)]) == 0, capfd.readouterr().err
    assert capfd.readouterr().err == ""


def test_check_refuses_an_over_determined_stop_the_start_ik_cannot_solve(tmp_path, capfd):
    """A full pose (6 equations) for the 3-joint arm: the solve's IK would stop at Not_Enough_Degrees_Of_Freedom
    after the setup (and 32 CasADi warnings); check says so at once, keyed by the stop."""
    stop = "{frame: end_effector, position: [0.60, 0.80, 0.40], window: [2.0, 2.5]}"
    posed = "{frame: end_effector, position: [0.60, 0.80, 0.40], orientation: [1.0, 0.5, 0.3], window: [2.0, 2.5]}"
    path = _problem(tmp_path, "arm_3dof_waypoints.yaml", edits=[(stop, posed)])
    err = _refused(capfd, ["check", str(path)])
    assert err.startswith("springocp: constraints.frame_stops[1]: 6 pose equations (3 position, 3 orientation) "
                          "for 3 joints"), err


def _chain_urdf(n_links: int) -> str:
    inertial = '<inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0" iyz="0"/></inertial>'
    links = "".join(f'<link name="l{k}">{inertial}</link>' for k in range(n_links))
    joints = "".join(f'<joint name="j{k}" type="revolute"><parent link="l{k - 1}"/><child link="l{k}"/>'
                     '<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>' for k in range(1, n_links))
    return f'<robot name="chain">{links}{joints}</robot>'


def test_a_deep_chain_is_read_without_recursion_and_too_many_links_are_refused(tmp_path):
    path = tmp_path / "deep.urdf"
    path.write_text(_chain_urdf(MAX_LINKS))
    assert len(read_urdf(path).limits) == MAX_LINKS - 1
    path.write_text(_chain_urdf(MAX_LINKS + 1))
    with pytest.raises(UrdfError, match=f"{MAX_LINKS + 1} links; a URDF may have at most {MAX_LINKS}"):
        read_urdf(path)
