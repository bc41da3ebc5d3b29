"""Output files for a designer: springs and their realization as CSV, the motion as CSV.

Every CSV starts with one header line of column names, then ``#`` comment lines (what the file is, the
joint, the units, the sign convention), then the rows. The header comes first because
``numpy.genfromtxt(path, delimiter=",", names=True, comments="#")`` takes its names from the first line,
commented or not (a comment first made it read the names from that comment: "got 46 columns instead of
6", issue 22); ``pandas.read_csv(path, comment="#")`` reads it the same way. The files and their columns
are listed in the README ("Output files").
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from springocp.report.figures import unit

#: grid points of a spring CSV and of a realization
SPRING_POINTS = 401
REALIZATION_POINTS = 2001


def csv_text(comments: list[str], columns: list[str], values: list[np.ndarray]) -> str:
    """The CSV text: the column names, the ``# comment`` lines, the rows (module docstring)."""
    buf = io.StringIO()
    buf.write(",".join(columns) + "\n")
    for line in comments:
        buf.write(f"# {line}\n")
    np.savetxt(buf, np.column_stack([np.asarray(v, float) for v in values]), delimiter=",", fmt="%.12g")
    return buf.getvalue()


def _write_csv(path: Path, comments: list[str], columns: list[str], values: list[np.ndarray]) -> None:
    Path(path).write_text(csv_text(comments, columns, values), encoding="utf-8")


def parse_csv(text: str) -> dict[str, np.ndarray]:
    """The text of a CSV written here as {column name: values}."""
    body = [ln for ln in text.splitlines() if not ln.startswith("#")]
    names = body[0].split(",")
    data = np.loadtxt(body[1:], delimiter=",", ndmin=2)
    return {name: data[:, k] for k, name in enumerate(names)}


def read_csv(path: str | Path) -> dict[str, np.ndarray]:
    """A CSV written here as {column name: values}."""
    return parse_csv(Path(path).read_text(encoding="utf-8"))


def spring_csv_writer(joint: str, kind: str, q: np.ndarray, torque: np.ndarray, dtorque: np.ndarray,
                      description: str = ""):
    """``write(path)`` of ``spring_<joint>.csv``: q, torque w(q), stiffness −dw/dq."""
    qu, tu, ku = unit(kind, "position"), unit(kind, "torque"), unit(kind, "stiffness")

    def write(path: Path) -> None:
        _write_csv(Path(path), [
            f"spring on joint {joint} ({kind}){': ' + description if description else ''}",
            f"units: q [{qu}], torque [{tu}], stiffness [{ku}]",
            "torque: what the spring applies to the joint, positive along the joint axis (the actuator "
            "supplies u = u0 - torque)",
            "stiffness: -d torque/dq (positive where the spring pushes back, Schmit & Okada eq. 63)",
        ], ["q", "torque", "stiffness"], [q, torque, -np.asarray(dtorque, float)])

    return write


class TextFile:
    """An export whose text can also be had without a file: ``text()``; ``self(path)`` writes it."""

    def __init__(self, text):
        self.text = text

    def __call__(self, path: Path) -> None:
        Path(path).write_text(self.text(), encoding="utf-8")


def realization_csv_writer(real, kind: str, torque_unit: str | None = None, stiffness_unit: str = "N/m"):
    """``write(path)`` of ``spring_<joint>_spool.csv``: the spool(s) of a
    :class:`springocp.analysis.realization.Realization`.

    Columns: q, torque_designed, per spool i (1 = main, 2 = counter) angle_i, radius_i, elongation_i,
    torque_i (re-evaluated from radius_i alone), torque_realized (their sum), and for revolute joints the
    spool contour x_i, y_i in the spool's frame. Comment lines give k, s₀, n and the winding of each spool;
    ``stiffness_unit`` is k's unit (torques per kg of body mass make it N/m per kg).
    """
    from springocp.analysis.realization import reevaluate, spool_contour

    qu, tu = unit(kind, "position"), torque_unit or unit(kind, "torque")
    arm = "m" if kind != "prismatic" else "m/m"

    def text() -> str:
        comments = [f"spool realization of the spring on joint {real.joint} ({kind}): {real.mode}; {real.note}",
                    "a linear spring of stiffness k on a cable over a spool of moment arm r_s, turning n q "
                    "(ratio n): s = s0 + n * integral of r_s dq, torque on the joint = -+ n k s r_s "
                    "(docs/outputs.md)",
                    f"units: q [{qu}], torque [{tu}], angle_i [rad] (spool i turned by n_i q), radius [{arm}], "
                    "elongation [m], contour x, y [m]"]
        columns, values = ["q", "torque_designed"], [real.q, real.designed]
        for i, sp in enumerate(real.spools, start=1):
            comments.append(f"spool {i} ({sp.role}): stiffness k = {sp.stiffness:.10g} {stiffness_unit}, "
                            f"pretension s0 = {sp.pretension:.10g} m, ratio n = {sp.ratio:.10g}, stretches as q "
                            f"{'increases' if sp.direction > 0 else 'decreases'} (torque on the joint "
                            f"{'-' if sp.direction > 0 else '+'}n k s r_s)")
            columns += [f"angle_{i}", f"radius_{i}", f"elongation_{i}", f"torque_{i}"]
            values += [sp.angle, sp.radius, sp.elongation, reevaluate(sp)]
        columns.append("torque_realized")
        values.append(real.realized)
        if kind != "prismatic":
            for i, sp in enumerate(real.spools, start=1):
                x, y, _ = spool_contour(sp)
                columns += [f"x_{i}", f"y_{i}"]
                values += [x, y]
        comments.append(f"relative error max|torque_realized - torque_designed| / max|torque_designed| = "
                        f"{real.error():.3g}")
        return csv_text(comments, columns, values)

    return TextFile(text)


def realization_error(columns: dict[str, np.ndarray], real) -> float:
    """The realization's error re-evaluated from the radii of a realization file's ``columns`` (as read
    back from its text): s = s₀ + ∫ r dq by the trapezoidal rule, τ = ∓k s r (k, s₀ and the winding of
    ``real``'s spools), summed over the spools, against torque_designed: max|τ − w| / max|w|."""
    from springocp.analysis.realization import reevaluate

    cols = columns
    total = np.zeros_like(cols["q"])
    for i, sp in enumerate(real.spools, start=1):
        total += reevaluate(sp, cols["q"], cols[f"radius_{i}"])
    designed = cols["torque_designed"]
    scale = float(np.max(np.abs(designed)))
    return float(np.max(np.abs(total - designed)) / scale) if scale else 0.0


def trajectory_csv_writer(t: np.ndarray, names: list[str], kinds: list[str], columns: dict[str, np.ndarray],
                          quantities: dict[str, str]):
    """``write(path)`` of ``trajectory.csv``: t and, per joint, each of ``columns`` (name -> (n_t, n_joints)),
    column ``<name>_<joint>``; ``quantities`` maps a column name to its quantity (position, velocity, torque)."""

    def write(path: Path) -> None:
        heads, values = ["t"], [t]
        units = ["t [s]"]
        for key, table in columns.items():
            table = np.asarray(table)
            for j, joint in enumerate(names):
                heads.append(f"{key}_{joint}")
                values.append(table[:, j])
                units.append(f"{key}_{joint} [{unit(kinds[j], quantities[key])}]")
        _write_csv(Path(path), ["motion at the dense samples of arrays.npz (t, q, qd, u, u0, w)",
                                "units: " + ", ".join(units)], heads, values)

    return write
