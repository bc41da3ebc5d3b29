"""URDF files read and checked as untrusted input, with the standard library only (no Pinocchio).

urdfdom (Pinocchio's URDF parser) reports some defects only as lines on stderr and goes on with another
robot: a ``<mass value="nan"/>`` drops the link's inertial, a negative mass or a zero joint axis is
loaded as written, ``lower > upper`` is kept. Other defects (``lower="abc"``, a cycle, not XML) make it
raise a bare ``ValueError`` after printing its reasons. :func:`read_urdf` parses the file itself first
(the standard library's expat, no DOCTYPE or ENTITY declaration, at most :data:`MAX_BYTES`) and raises
:class:`UrdfError` naming the link or joint, its line, and what is wrong:

* structure: root ``<robot>``; named, unique links and joints; every joint's parent and child links
  exist, no link has two parents, one root link, no cycle;
* joints: revolute, continuous, prismatic or fixed (floating and planar are refused); finite ``origin``
  and a finite, non-zero ``axis``; ``<limit>`` (required for revolute and prismatic) with finite
  numbers, effort and velocity given, ``lower <= upper``; ``<mimic>`` naming another moving joint, with
  finite multiplier and offset;
* inertias: finite mass >= 0, a finite inertia matrix that is zero (a point mass) or positive definite
  with principal moments obeying the triangle inequality; every moving link's rigid body (the link and
  the links fixed to it) has an ``<inertial>``, and every moving joint moves some mass.

Both the schema (:mod:`springocp.problem`, joint names and limits for ``check``) and the model
(:mod:`springocp.model.urdf_checks`, which builds Pinocchio's model from the checked bytes) read URDFs
through here: one reader, one set of checks. Mimic joints are returned so that callers can lock them
(springocp does not couple joints).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from xml.parsers import expat

import numpy as np

#: the largest URDF read (the UR5's is 12 kB, example-robot-data's largest a few hundred kB)
MAX_BYTES = 4 * 1024 * 1024
#: the most links a URDF may have (a humanoid has ~50; Pinocchio and the CasADi graphs grow with it)
MAX_LINKS = 1000
#: joint types springocp models (continuous joints become revolute ones without position limits)
SUPPORTED_TYPES = ("revolute", "continuous", "prismatic", "fixed")
MOVING_TYPES = ("revolute", "continuous", "prismatic")
#: principal moments may break the triangle inequality by this fraction of the largest (rounded files)
TRIANGLE_TOLERANCE = 1e-6


class UrdfError(ValueError):
    """A URDF refused before use: ``message`` names the link or joint, what is wrong and the line."""

    def __init__(self, message: str):
        self.message = message
        super().__init__(message)


@dataclass(frozen=True)
class MimicJoint:
    """A joint whose URDF says q = multiplier · q_master + offset (``<mimic>``)."""

    name: str
    master: str
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass
class UrdfFile:
    """A checked URDF: its bytes (what Pinocchio is given), mimic joints, position limits of moving joints."""

    path: Path
    data: bytes
    mimic: list[MimicJoint] = field(default_factory=list)
    limits: dict[str, tuple[float, float]] = field(default_factory=dict)
    #: the parsed element tree (safe: parsed by :func:`read_urdf`, every attribute used checked)
    root: ET.Element | None = None


# --- reading ------------------------------------------------------------------------------------------
def _parse(data: bytes) -> tuple[ET.Element, dict]:
    """The element tree of ``data`` and each element's line; DOCTYPE/ENTITY declarations refused (a billion
    laughs needs them; expat fetches no external entity, refusing the declaration is the simple rule)."""
    parser = expat.ParserCreate()
    parser.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    builder = ET.TreeBuilder()
    lines: dict = {}

    def start(tag, attrs):
        lines[builder.start(tag, attrs)] = parser.CurrentLineNumber

    def refuse(*_):
        raise UrdfError(f"a DOCTYPE or ENTITY declaration is not accepted in a URDF (line {parser.CurrentLineNumber})")

    parser.StartElementHandler = start
    parser.EndElementHandler = builder.end
    parser.StartDoctypeDeclHandler = refuse
    parser.EntityDeclHandler = refuse
    parser.ExternalEntityRefHandler = refuse
    try:
        parser.Parse(data, True)
    except expat.ExpatError as exc:
        raise UrdfError(f"not valid XML: {expat.ErrorString(exc.code)} (line {exc.lineno}, column {exc.offset})") \
            from None
    return builder.close(), lines


def _read_bytes(path: Path) -> bytes:
    try:
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise UrdfError(f"the file has {size} bytes; a URDF may have at most {MAX_BYTES} (4 MiB)")
        with path.open("rb") as f:
            data = f.read(MAX_BYTES + 1)
    except OSError as exc:
        raise UrdfError(f"cannot read {path}: {exc.strerror or exc}") from None
    if len(data) > MAX_BYTES:  # grown since stat
        raise UrdfError(f"the file has more than {MAX_BYTES} bytes (4 MiB), the most a URDF may have")
    return data


class _Where:
    """Names an element for messages: ``link 'forearm'`` and the line of the element at fault."""

    def __init__(self, lines: dict):
        self.lines = lines

    def error(self, owner: ET.Element, element: ET.Element, message: str) -> UrdfError:
        name = owner.get("name")
        sep = " " if message.split(" ", 1)[0] in _VERBS else ": "  # "joint 'elbow' has type planar"
        return UrdfError(f"{owner.tag} {name!r}{sep}{message} (line {self.lines.get(element, '?')})")


_VERBS = ("has", "is", "needs", "moves", "mimics")


def _number(where: _Where, owner, element, attr: str, default: str | None = None) -> float:
    """A finite number from an attribute (urdfdom refuses nan and inf as well)."""
    text = element.get(attr, default)
    if text is None:
        raise where.error(owner, element, f"<{element.tag}> needs {attr}")
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise where.error(owner, element, f"{element.tag} {attr} {text!r} is not a finite number")
    return value


def _vector(where: _Where, owner, element, attr: str, default: str) -> np.ndarray:
    text = element.get(attr, default)
    parts = text.split()
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise where.error(owner, element, f"{element.tag} {attr}={text!r} is not three finite numbers")
    return np.array(values)


def _origins(where: _Where, owner: ET.Element) -> None:
    """Every ``<origin>`` under a link or joint (inertial, visual, collision): finite xyz and rpy."""
    for origin in owner.iter("origin"):
        _vector(where, owner, origin, "xyz", "0 0 0")
        _vector(where, owner, origin, "rpy", "0 0 0")


def read_urdf(path: str | Path) -> UrdfFile:
    """Read and check a URDF (module docstring); :class:`UrdfError` on the first defect found."""
    path = Path(path)
    data = _read_bytes(path)
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[: exc.start].count(b"\n") + 1
        raise UrdfError(f"not UTF-8: byte 0x{data[exc.start]:02x} at line {line}") from None
    root, lines = _parse(data)
    where = _Where(lines)
    if root.tag != "robot":
        raise UrdfError(f"the root element is <{root.tag}>, not <robot> (line {lines.get(root, '?')})")
    links = _links(where, root)
    joints = _joints(where, root, links)
    order = _tree(where, links, joints)
    out = UrdfFile(path, data, root=root)
    for joint in joints.values():
        kind = joint.get("type")
        if kind in MOVING_TYPES:
            out.limits[joint.get("name")] = _limits(where, joint, kind)
    out.mimic = _mimics(where, joints)
    _inertias(where, links, joints, order)
    return out


# --- structure ----------------------------------------------------------------------------------------
def _named(where: _Where, root: ET.Element, tag: str) -> dict[str, ET.Element]:
    out: dict[str, ET.Element] = {}
    for element in root.findall(tag):
        name = element.get("name")
        if not name:
            raise UrdfError(f"a <{tag}> without a name (line {where.lines.get(element, '?')})")
        if name in out:
            raise where.error(element, element, f"is the second {tag} of this name")
        out[name] = element
    return out


def _links(where: _Where, root: ET.Element) -> dict[str, ET.Element]:
    links = _named(where, root, "link")
    if not links:
        raise UrdfError("the robot has no <link>")
    if len(links) > MAX_LINKS:
        raise UrdfError(f"{len(links)} links; a URDF may have at most {MAX_LINKS}")
    for link in links.values():
        _origins(where, link)
    return links


def _joints(where: _Where, root: ET.Element, links: dict) -> dict[str, ET.Element]:
    joints = _named(where, root, "joint")
    for joint in joints.values():
        kind = joint.get("type")
        if kind in ("floating", "planar"):
            raise where.error(joint, joint, f"has type {kind}: springocp supports 1-DoF revolute, continuous and "
                                            "prismatic joints (and fixed ones) only")
        if kind not in SUPPORTED_TYPES:
            raise where.error(joint, joint, f"has an unknown type {kind!r}; one of {', '.join(SUPPORTED_TYPES)}")
        for end in ("parent", "child"):
            element = joint.find(end)
            if element is None or not element.get("link"):
                raise where.error(joint, joint, f"needs <{end} link=...>")
            if element.get("link") not in links:
                raise where.error(joint, element, f"{end} link {element.get('link')!r} is not a <link> of the file")
        if joint.find("parent").get("link") == joint.find("child").get("link"):
            raise where.error(joint, joint, "has the same link as parent and child")
        _origins(where, joint)
        if kind in MOVING_TYPES:
            axis = joint.find("axis")
            if axis is not None and np.linalg.norm(_vector(where, joint, axis, "xyz", "1 0 0")) < 1e-12:
                raise where.error(joint, axis, "axis xyz is zero: a joint needs a direction")
    return joints


def _tree(where: _Where, links: dict, joints: dict) -> list[str]:
    """One parent per link, one root link, every link reached from it (else a cycle); the links top-down."""
    parent_joint: dict[str, ET.Element] = {}
    for joint in joints.values():
        child = joint.find("child").get("link")
        if child in parent_joint:
            first = parent_joint[child].get("name")
            raise where.error(joint, joint.find("child"), f"link {child!r} has two parents (joints {first!r} and "
                                                          f"{joint.get('name')!r}); a URDF is a tree")
        parent_joint[child] = joint
    roots = [name for name in links if name not in parent_joint]
    if len(roots) > 1:
        raise UrdfError(f"two root links {roots[0]!r} and {roots[1]!r} (line {where.lines.get(links[roots[1]])}): "
                        "every link but one needs a parent joint")
    children: dict[str, list[str]] = {}
    for joint in joints.values():
        children.setdefault(joint.find("parent").get("link"), []).append(joint.find("child").get("link"))
    reached, order = set(roots), list(roots)
    for link in order:  # grows while read: breadth first
        for child in children.get(link, []):
            if child not in reached:
                reached.add(child)
                order.append(child)
    unreached = [name for name in links if name not in reached]
    if unreached:
        cycle, link = [], unreached[0]
        while link not in cycle:
            cycle.append(link)
            link = parent_joint[link].find("parent").get("link")
        names = [parent_joint[lk].get("name") for lk in cycle[cycle.index(link):]]
        joint = parent_joint[link]
        raise where.error(joint, joint, "is part of a cycle of joints " + ", ".join(map(repr, names))
                          + "; a URDF is a tree")
    return order


def _limits(where: _Where, joint: ET.Element, kind: str) -> tuple[float, float]:
    """Position limits of a moving joint (±inf for continuous), every ``<limit>`` number checked."""
    limit = joint.find("limit")
    if limit is None:
        if kind != "continuous":
            raise where.error(joint, joint, f"is {kind} and needs <limit lower= upper= effort= velocity=>")
        return -math.inf, math.inf
    effort = _number(where, joint, limit, "effort")
    velocity = _number(where, joint, limit, "velocity")
    del effort, velocity  # checked only: Pinocchio reads them
    lower = _number(where, joint, limit, "lower", "0")
    upper = _number(where, joint, limit, "upper", "0")
    for element, attrs in (("safety_controller", ("soft_lower_limit", "soft_upper_limit", "k_position",
                                                  "k_velocity")), ("dynamics", ("damping", "friction")),
                           ("calibration", ("rising", "falling"))):
        for sub in joint.findall(element):
            for attr in attrs:
                if sub.get(attr) is not None:
                    _number(where, joint, sub, attr)
    if kind == "continuous":
        return -math.inf, math.inf
    if lower > upper:
        raise where.error(joint, limit, f"limit lower {lower:g} is above upper {upper:g}")
    return lower, upper


def _mimics(where: _Where, joints: dict) -> list[MimicJoint]:
    out = []
    for joint in joints.values():
        mimic = joint.find("mimic")
        if mimic is None:
            continue
        name, master = joint.get("name"), mimic.get("joint")
        if joint.get("type") not in MOVING_TYPES:
            raise where.error(joint, mimic, "is fixed and cannot mimic another joint")
        if not master or master not in joints or master == name:
            raise where.error(joint, mimic, f"mimic joint {master!r} is not another joint of the file")
        if joints[master].get("type") not in MOVING_TYPES:
            raise where.error(joint, mimic, f"mimics {master!r}, which is a fixed joint")
        if joints[master].find("mimic") is not None:
            raise where.error(joint, mimic, f"mimics {master!r}, which itself mimics another joint")
        out.append(MimicJoint(name, master, _number(where, joint, mimic, "multiplier", "1"),
                              _number(where, joint, mimic, "offset", "0")))
    return out


# --- inertias -----------------------------------------------------------------------------------------
def _inertial(where: _Where, link: ET.Element, inertial: ET.Element) -> float:
    """The mass of a link's ``<inertial>``, its mass and inertia checked."""
    mass_el = inertial.find("mass")
    if mass_el is None:
        raise where.error(link, inertial, "<inertial> needs <mass value=...>")
    text = mass_el.get("value")
    try:
        mass = float(text)
    except (TypeError, ValueError):
        mass = math.nan
    if not (math.isfinite(mass) and mass >= 0):
        raise where.error(link, mass_el, f"mass {text!r} is not a finite non-negative number")
    inertia_el = inertial.find("inertia")
    if inertia_el is None:
        raise where.error(link, inertial, "<inertial> needs <inertia ixx= ixy= ixz= iyy= iyz= izz=>")
    i = {k: _number(where, link, inertia_el, k) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
    matrix = np.array([[i["ixx"], i["ixy"], i["ixz"]], [i["ixy"], i["iyy"], i["iyz"]],
                       [i["ixz"], i["iyz"], i["izz"]]])
    if np.any(matrix != 0):
        moments = np.linalg.eigvalsh(matrix)
        if moments[0] <= 0:
            raise where.error(link, inertia_el, f"inertia is not positive definite (principal moments "
                                                f"{', '.join(f'{m:.6g}' for m in moments)})")
        if moments[0] + moments[1] < moments[2] * (1 - TRIANGLE_TOLERANCE):
            raise where.error(link, inertia_el, f"inertia breaks the triangle inequality: principal moments "
                                                f"{moments[0]:.6g} + {moments[1]:.6g} < {moments[2]:.6g}")
    return mass


def _inertias(where: _Where, links: dict, joints: dict, order: list[str]) -> None:
    """Every inertial checked; each moving joint's body has an inertial and its subtree some mass.
    ``order``: the links top-down (:func:`_tree`); loops, not recursion (a chain may be thousands deep)."""
    mass = {name: _inertial(where, link, link.find("inertial")) if link.find("inertial") is not None else None
            for name, link in links.items()}
    parent_joint = {j.find("child").get("link"): j for j in joints.values()}
    body, subtree = {}, {name: mass[name] or 0.0 for name in links}  # body: the link a fixed chain hangs on
    for link in order:
        joint = parent_joint.get(link)
        fixed = joint is not None and joint.get("type") == "fixed"
        body[link] = body[joint.find("parent").get("link")] if fixed else link
    with_inertial = {body[name] for name in links if mass[name] is not None}
    for link in reversed(order):
        if link in parent_joint:
            subtree[parent_joint[link].find("parent").get("link")] += subtree[link]
    for joint in joints.values():
        if joint.get("type") not in MOVING_TYPES:
            continue
        child = joint.find("child").get("link")
        if child not in with_inertial:
            raise where.error(links[child], links[child], f"is moved by joint {joint.get('name')!r} but has no "
                                                          "<inertial> (nor has any link fixed to it)")
        if subtree[child] <= 0:
            raise where.error(joint, joint, "moves no mass (every link it carries has mass 0): its torque would "
                                            "not determine its motion")
