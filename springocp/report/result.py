"""The result of one solve and how it is written: atomically, ``result.json`` last.

``result.json`` fields (stable; other tools read them) are documented in the README: problem, kind,
source, formulation, status, success, message, objective, iterations, build_time_s, solve_time_s, nlp,
metrics, details, verification, arrays, figures, provenance, springocp_version, written_at.
``verification`` is the block of :mod:`springocp.analysis.verification` (null when the solve failed).

Every file is created with mode 0644 and every folder 0755 (whatever the umask; ``mkstemp`` alone would
leave 0600, ``mkdir`` under umask 000 0777), through a temporary file in the same folder renamed into
place. Every path written is resolved and checked to lie inside the output folder (:func:`inside`); the
names of figures and exports (which carry joint names, e.g. ``spring_<joint>.csv``) are slugged to
``[A-Za-z0-9_.-]`` first (:func:`safe_file_name`).

Results first, talk later (issue 22): :meth:`Result.write` writes ``arrays.npz``, ``warm_start.npz`` and
``result.json`` before any figure or export; a figure or export that fails leaves a note (``notes`` in
``result.json`` and in the summary), never a lost result. ``provenance`` records the SHA-256 of the
canonical JSON (``json.dumps(sort_keys=True)``) of the stored problem (``problem_sha256``), of the bytes of
``arrays.npz`` (``arrays_sha256``) and of the recorded numbers (``record_sha256``: objective, metrics,
details, status, success), which ``springocp verify`` checks (:func:`integrity_checks`).
:meth:`Result.read` loads a written folder back.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import json
import math
import os
import re
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

RESULT_FILE = "result.json"
ARRAYS_FILE = "arrays.npz"
#: every NLP the run solved, by structure (:mod:`springocp.solve.warm`): what ``--warm-start DIR`` reads
WARM_START_FILE = "warm_start.npz"
#: mode of every file written here: readable by all, writable by the owner
FILE_MODE = 0o644
#: mode of every folder created here
DIR_MODE = 0o755
#: characters a written file's name (or a default output folder's, or a sweep's) may hold; others become ``_``
SAFE_NAME = re.compile(r"[A-Za-z0-9_.-]+")
UNSAFE_CHAR = re.compile(r"[^A-Za-z0-9_.-]")
#: the fields of result.json whose canonical JSON ``provenance.record_sha256`` hashes
RECORD_FIELDS = ("status", "success", "objective", "metrics", "details")


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, (np.bool_,)):
        return bool(value)
    if isinstance(value, Path):
        return str(value)
    return value


def is_safe_name(name: str) -> bool:
    """Whether ``name`` is one path component of ``[A-Za-z0-9_.-]`` (ASCII only), not ``.`` or ``..``."""
    return isinstance(name, str) and SAFE_NAME.fullmatch(name) is not None and name not in (".", "..")


def safe_file_name(name: str) -> str:
    """``name`` with every character outside ``[A-Za-z0-9_.-]`` replaced by ``_`` (a joint called
    ``../x`` makes ``spring_.._x.csv``, one component); ``.``, ``..`` and "" become ``_``."""
    slug = UNSAFE_CHAR.sub("_", str(name))
    return slug if slug not in ("", ".", "..") else "_"


def inside(root: str | Path, name: str | Path) -> Path:
    """``root/name`` resolved, after checking that it lies inside ``root`` (resolved; symbolic links
    followed). Raises ``ValueError`` for a path that escapes (``..``, an absolute name, a link out)."""
    base = Path(root).resolve()
    target = (base / name).resolve()
    if target != base and base not in target.parents:
        raise ValueError(f"refusing to write {target}: outside the output folder {base}")
    return target


def make_dirs(path: str | Path) -> Path:
    """Create ``path`` and its missing parents, each created folder mode 0755 whatever the umask."""
    path = Path(path)
    missing = []
    probe = path
    while not probe.exists() and probe != probe.parent:
        missing.append(probe)
        probe = probe.parent
    path.mkdir(parents=True, exist_ok=True)
    for folder in missing:
        os.chmod(folder, DIR_MODE)
    return path


def canonical_sha256(value: Any) -> str:
    """SHA-256 (hex) of ``json.dumps(value, sort_keys=True)`` after the JSON conversion of result.json
    (non-finite numbers as null): the same digest from the object before writing and from the parsed file."""
    text = json.dumps(_jsonable(value), sort_keys=True, allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def bytes_sha256(path: str | Path) -> str:
    """SHA-256 (hex) of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def integrity_checks(folder: str | Path, data: dict) -> dict:
    """The hash checks of a written result (``data``: its parsed result.json) as verification checks
    (value 0 when the digest matches, 1 when it does not or was never recorded; threshold 0):
    ``problem_hash`` (provenance.problem), ``arrays_hash`` (arrays.npz), ``record_hash`` (objective,
    metrics, details, status, success)."""
    prov = data.get("provenance") or {}
    arrays = (data.get("arrays") or {}).get("file")
    actual = {"problem_hash": canonical_sha256(prov.get("problem")),
              "record_hash": canonical_sha256({k: data.get(k) for k in RECORD_FIELDS})}
    try:
        actual["arrays_hash"] = bytes_sha256(inside(folder, arrays)) if arrays else ""
    except (OSError, ValueError):
        actual["arrays_hash"] = "unreadable"
    keys = {"problem_hash": "problem_sha256", "arrays_hash": "arrays_sha256", "record_hash": "record_sha256"}
    out = {}
    for name, key in keys.items():
        recorded = prov.get(key)
        ok = isinstance(recorded, str) and recorded == actual[name]
        out[name] = {"value": 0.0 if ok else 1.0, "threshold": 0.0, "passed": ok,
                     "recorded": recorded, "actual": actual[name]}
    return out


def _publish(tmp: str | Path, path: Path) -> None:
    """Give the finished temporary file mode 0644 and rename it into place (atomic on one filesystem)."""
    os.chmod(tmp, FILE_MODE)
    os.replace(tmp, path)


def write_atomic(path: str | Path, write: Callable[[str], Any], suffix: str = ".tmp") -> Path:
    """Create ``path`` (mode 0644) by ``write(temporary_path)`` and a rename; no partial file is ever seen.

    ``suffix`` is the temporary file's (``.npz`` keeps ``numpy.savez`` from appending one, ``.png``
    tells matplotlib the format).
    """
    path = Path(path)
    make_dirs(path.parent)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    try:
        write(tmp)
        _publish(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_json_atomic(path: str | Path, payload: dict) -> None:
    """Write JSON (non-finite numbers as null) through a temporary file renamed into place, mode 0644."""
    text = json.dumps(_jsonable(payload), indent=2, allow_nan=False) + "\n"
    write_atomic(path, lambda tmp: Path(tmp).write_text(text))


def invalidate_result(out_dir: str | Path) -> None:
    """Remove a previous ``result.json`` so an interrupted run never leaves a finished-looking one."""
    path = Path(out_dir) / RESULT_FILE
    if path.exists():
        path.unlink()


def verification_line(verification: dict | None) -> str:
    """One line for the terminal: passed with the number of checks, or which checks failed and by how much."""
    if not verification:
        return "verification: not run"
    if verification.get("error"):
        return f"verification: FAILED ({verification['error']})"
    if verification.get("applicable") is False:
        return f"verification: {verification.get('method', 'not applicable')}"
    checks = verification.get("checks", {})

    def num(value) -> float:
        return math.nan if value is None else float(value)

    if verification.get("passed"):
        worst = max(checks.items(), default=None,
                    key=lambda kv: num(kv[1]["value"]) / kv[1]["threshold"] if kv[1]["threshold"] else 0.0)
        tail = f"; closest {worst[0]} {num(worst[1]['value']):.2g} ≤ {worst[1]['threshold']:.2g}" if worst else ""
        return f"verification: passed ({len(checks)} checks{tail})"
    def part(name: str, c: dict) -> str:
        if "recorded" in c:  # a hash check (integrity_checks)
            return f"{name} {'not recorded' if not c['recorded'] else 'does not match'}"
        text = f"{name} {num(c['value']):.3g} > {c['threshold']:.3g}"
        if isinstance(c.get("moved"), dict):  # an objective check names the term that moved, and what to do
            m = c["moved"]
            text += (f" ({m.get('term')} moved: {num(m.get('recomputed')):.4g} re-evaluated, "
                     f"{num(m.get('recorded')):.4g} recorded; {c.get('advice', '')})")
        return text

    parts = [part(name, checks[name]) for name in verification.get("failed", []) if name in checks]
    return "verification: FAILED " + "; ".join(parts)


def ledger_line(verification: dict | None) -> str | None:
    """The energy ledger of the verification (``info.energy_ledger``, :mod:`springocp.analysis.energy`) in one
    line: input + stiffness work − losses = Δkinetic + Δgravity + Δelastic, the residual, and where it does not
    close what is unexplained; None without a ledger."""
    book = ((verification or {}).get("info") or {}).get("energy_ledger")
    if not isinstance(book, dict) or not isinstance(book.get("total"), dict):
        return None
    t = book["total"]

    def j(key) -> str:
        return f"{float(t.get(key, 0.0)):.4g}"

    line = (f"energy: input {j('drive_input')} J" + (f" + stiffness work {j('stiffness_work')} J"
                                                     if t.get("stiffness_work") else "")
            + f" − losses {j('losses')} J = Δkinetic {j('kinetic')} + Δgravity {j('gravity')} + Δelastic "
            f"{j('elastic')} J, residual {float(t.get('residual', 0.0)):.2g} J")
    check = ((verification or {}).get("checks") or {}).get("energy_ledger") or {}
    if check and not check.get("passed", True):
        line += f"; DOES NOT CLOSE: {check.get('unexplained', check.get('at', ''))}"
    if book.get("ideal_sources"):
        line += f"; ideal sources (no energy priced): {', '.join(book['ideal_sources'])}"
    return line


@dataclass
class Result:
    """One solved (or failed) problem. ``figures`` maps a PNG file name to a function making the figure."""

    problem: str
    kind: str
    formulation: str
    status: str
    success: bool
    objective: float
    iterations: int = 0
    build_time_s: float = 0.0
    solve_time_s: float = 0.0
    nlp: dict[str, int] = field(default_factory=dict)
    metrics: dict[str, Any] = field(default_factory=dict)
    arrays: dict[str, np.ndarray] = field(default_factory=dict)
    figures: dict[str, Callable[[], Any]] = field(default_factory=dict)
    #: further output files (CSV, animations, realizations): file name -> ``write(path)`` writing that file;
    #: written (atomically, through a temporary of the same suffix) with the figures, listed in ``files``
    exports: dict[str, Callable[[Path], Any]] = field(default_factory=dict)
    message: str = ""
    source: str = ""
    details: dict[str, Any] = field(default_factory=dict)
    #: overrides, resolved problem, source hash, versions (:mod:`springocp.report.provenance`); filled by
    #: :func:`springocp.solve_problem` (the API and the CLI), never by the workflows' numbers
    provenance: dict[str, Any] = field(default_factory=dict)
    #: the checks of the solution outside its transcription (:func:`springocp.workflows.verify`): passed,
    #: method, checks {name: {value, threshold, passed}}; filled by :func:`springocp.workflows.run_problem`
    verification: dict[str, Any] | None = None
    #: the solutions of the NLPs solved (:class:`springocp.solve.warm.SolveLog`), saved for warm starts
    solves: Any = None
    #: what post-processing could not do (a figure or export that failed, a spring no spool realizes);
    #: ``notes`` in result.json, and lines of the summary. The result stands without them.
    notes: list[str] = field(default_factory=list)

    @property
    def verified(self) -> bool:
        """Solved and its verification passed (a not-applicable verification passes)."""
        return bool(self.success and self.verification is not None and self.verification.get("passed"))

    def _headline(self) -> str:
        """The summary's first line: a successful solve whose verification failed says so first."""
        head = f"{self.problem} [{self.formulation}]: {self.status}"
        if self.success and self.verification is not None and not self.verification.get("passed"):
            return f"solved, NOT VERIFIED: {head}"
        return head

    def _objective_label(self) -> str:
        """The name of the Hermite-time objective split's ``effort`` term: ``electrical_energy`` when the cost
        is the drives' electrical energy (the workflow names that term ``effort`` whatever it is), else
        ``effort``. A state-space split names its terms after the cost terms already."""
        problem = (self.provenance or {}).get("problem") or {}
        cost = json.dumps(_jsonable(problem.get("cost") if isinstance(problem, dict) else None))
        electrical = "electrical_energy" in cost and '"effort"' not in cost
        return "electrical_energy" if electrical else "effort"

    def _post_notes(self) -> list[str]:
        """Springs left unrealized (``metrics.spring_realization[j].mode == "unrealized"``) and ``notes``."""
        report = self.metrics.get("spring_realization")
        lines = [f"spring {joint}: {entry.get('note', 'not realized')}" for joint, entry in
                 (report.items() if isinstance(report, dict) else ())
                 if isinstance(entry, dict) and entry.get("mode") == "unrealized"]
        return lines + list(self.notes)

    def summary(self) -> str:
        """A few lines for the terminal; the first says "solved, NOT VERIFIED" when that is the case."""
        lines = [self._headline(), f"  objective {self.objective:.6g}  iterations {self.iterations}  "
                       f"build {self.build_time_s:.2f} s  solve {self.solve_time_s:.2f} s"]
        if self.message:  # the full text is in result.json; keep the terminal readable
            for part in self.message.split("; ")[:4]:
                lines.append(f"  {part}")
            if self.message.count("; ") >= 4:
                lines.append(f"  ... ({self.message.count('; ') - 3} more in result.json)")
        if self.verification is not None:
            lines.append(f"  {verification_line(self.verification)}")
            ledger = ledger_line(self.verification)
            if ledger:
                lines.append(f"  {ledger}")
        for key, value in self.metrics.items():
            if isinstance(value, (int, float, np.floating)):
                lines.append(f"  {key}: {float(value):.6g}")
            elif isinstance(value, (list, tuple)) and len(value) <= 8 and all(
                isinstance(v, (int, float)) for v in value
            ):
                lines.append(f"  {key}: " + ", ".join(f"{float(v):.4g}" for v in value))
            elif key == "objective_terms" and isinstance(value, dict):  # the objective split into its terms
                label = self._objective_label()
                lines.append("  objective terms: " + ", ".join(
                    f"{label if k == 'effort' else k} {float(v):.6g}" for k, v in value.items()
                    if isinstance(v, (int, float))))
        lines += [f"  note: {note}" for note in self._post_notes()]
        return "\n".join(lines)

    def to_json(self, arrays_file: str | None, figure_files: list[str], export_files: list[str] | None = None) -> dict:
        """The ``result.json`` mapping (field names stable, see the README)."""
        from springocp import __version__

        return {
            "problem": self.problem,
            "kind": self.kind,
            "source": self.source,
            "formulation": self.formulation,
            "status": self.status,
            "success": bool(self.success),
            "message": self.message,
            "objective": self.objective,
            "iterations": self.iterations,
            "build_time_s": self.build_time_s,
            "solve_time_s": self.solve_time_s,
            "nlp": self.nlp,
            "metrics": self.metrics,
            "details": self.details,
            "verification": self.verification,
            "arrays": {"file": arrays_file, "names": sorted(self.arrays)} if arrays_file else None,
            "figures": figure_files,
            "files": list(export_files or []),
            "notes": list(self.notes),
            "provenance": self.provenance,
            "springocp_version": __version__,
            "written_at": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        }

    def write(self, out_dir: str | Path, figures: bool = True) -> Path:
        """Write the result first (``arrays.npz``, ``warm_start.npz``, then ``result.json`` with the hashes in
        ``provenance``), then figures and exports, then ``result.json`` again listing them.

        A figure or export that fails (a realization, a full disk, a path outside the folder) is a note,
        not an exception: the result is already on disk. Errors writing the result itself propagate.
        """
        out = make_dirs(out_dir)
        invalidate_result(out)
        arrays_file = None
        if self.arrays:
            arrays = {k: np.asarray(v) for k, v in self.arrays.items()}
            write_atomic(inside(out, ARRAYS_FILE), lambda tmp: np.savez(tmp, **arrays), suffix=".npz")
            arrays_file = ARRAYS_FILE
        else:
            (out / ARRAYS_FILE).unlink(missing_ok=True)
        if self.solves is not None and self.solves.entries:
            saved = self.solves.to_arrays()
            write_atomic(inside(out, WARM_START_FILE), lambda tmp: np.savez(tmp, **saved), suffix=".npz")
        else:
            (out / WARM_START_FILE).unlink(missing_ok=True)
        self._record_hashes(out, arrays_file)
        write_json_atomic(inside(out, RESULT_FILE), self.to_json(arrays_file, [], []))
        figure_files: list[str] = []
        if figures and self.figures:
            figure_files = save_figures(out, self.figures, self.notes)
        export_files = save_exports(out, self.exports, self.notes) if figures else []
        if figure_files or export_files or self.notes:
            write_json_atomic(inside(out, RESULT_FILE), self.to_json(arrays_file, figure_files, export_files))
        return out / RESULT_FILE

    def _record_hashes(self, out: Path, arrays_file: str | None) -> None:
        """``provenance.problem_sha256`` / ``arrays_sha256`` / ``record_sha256`` (module docstring)."""
        self.provenance = dict(self.provenance or {})
        self.provenance["problem_sha256"] = canonical_sha256(self.provenance.get("problem"))
        self.provenance["arrays_sha256"] = bytes_sha256(out / arrays_file) if arrays_file else ""
        record = self.to_json(arrays_file, [], [])
        self.provenance["record_sha256"] = canonical_sha256({k: record[k] for k in RECORD_FIELDS})

    @classmethod
    def read(cls, out_dir: str | Path) -> Result:
        """Load a folder written by :meth:`write` (``result.json`` and ``arrays.npz``); figures are empty.

        Raises :class:`springocp.errors.ProblemError` (keyed by the folder) when there is no finished
        result there, ``result.json`` is not one, or its arrays file is missing.
        """
        from springocp.errors import ProblemError

        out = Path(out_dir)
        path = out / RESULT_FILE
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise ProblemError(str(out), f"no {RESULT_FILE} (not a finished result)") from None
        except (OSError, ValueError) as exc:
            raise ProblemError(str(path), f"cannot read a result: {exc}") from None
        if not isinstance(data, dict) or not {"problem", "kind", "status", "success"} <= set(data):
            raise ProblemError(str(path), "not a springocp result (no problem, kind, status, success)")
        arrays: dict[str, np.ndarray] = {}
        listed = data.get("arrays") or {}
        if listed.get("file"):
            try:
                with np.load(out / listed["file"], allow_pickle=False) as npz:
                    arrays = {name: npz[name] for name in npz.files}
            except (OSError, ValueError) as exc:
                raise ProblemError(str(out / listed["file"]), f"cannot read the arrays: {exc}") from None

        solves = None
        if (out / WARM_START_FILE).exists():
            from springocp.solve.warm import SolveLog

            try:
                with np.load(out / WARM_START_FILE, allow_pickle=False) as npz:
                    solves = SolveLog.from_arrays({name: npz[name] for name in npz.files})
            except (OSError, ValueError) as exc:
                raise ProblemError(str(out / WARM_START_FILE), f"cannot read the saved solves: {exc}") from None

        def number(value, default=math.nan) -> float:
            return default if value is None else float(value)

        return cls(
            problem=data["problem"],
            kind=data["kind"],
            formulation=data.get("formulation", ""),
            status=data["status"],
            success=bool(data["success"]),
            objective=number(data.get("objective")),
            iterations=int(data.get("iterations") or 0),
            build_time_s=number(data.get("build_time_s"), 0.0),
            solve_time_s=number(data.get("solve_time_s"), 0.0),
            nlp=dict(data.get("nlp") or {}),
            metrics=dict(data.get("metrics") or {}),
            arrays=arrays,
            message=data.get("message", ""),
            source=data.get("source", ""),
            details=dict(data.get("details") or {}),
            provenance=dict(data.get("provenance") or {}),
            verification=data.get("verification"),
            solves=solves,
            notes=[str(n) for n in data.get("notes") or []],
        )


def _note_failure(notes: list[str] | None, what: str, exc: Exception) -> None:
    """Record a post-processing failure in ``notes``; without a list to record it in, raise."""
    if notes is None:
        raise exc
    note = f"{what} not written ({exc.__class__.__name__}: {exc})"
    if note not in notes:  # a result written twice says it once
        notes.append(note)


def save_figures(out: Path, makers: dict[str, Callable[[], Any]], notes: list[str] | None = None) -> list[str]:
    """Render each figure maker to ``out/<slugged name>`` through a temporary file; returns the names
    written. With ``notes`` (a list), a figure that fails is appended to it and skipped."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    for name, make in makers.items():
        safe = safe_file_name(name)
        try:
            target = inside(out, safe)
            fig = make()
            try:
                write_atomic(target, lambda tmp, fig=fig: fig.savefig(tmp, dpi=110, bbox_inches="tight"),
                             suffix=Path(safe).suffix or ".png")
            finally:
                plt.close(fig)
        except Exception as exc:  # noqa: BLE001 - a figure never loses the result (module docstring)
            _note_failure(notes, f"figure {safe}", exc)
            continue
        written.append(safe)
    return written


def save_exports(out: Path, writers: dict[str, Callable[[Path], Any]], notes: list[str] | None = None) -> list[str]:
    """Write each export (``name -> write(path)``) to ``out/<slugged name>`` through a temporary file; the
    names written. With ``notes`` (a list), an export that fails is appended to it and skipped."""
    written = []
    for name, write in writers.items():
        safe = safe_file_name(name)
        try:
            write_atomic(inside(out, safe), lambda tmp, write=write: write(Path(tmp)),
                         suffix=Path(safe).suffix or ".dat")
        except Exception as exc:  # noqa: BLE001 - an export never loses the result (module docstring)
            _note_failure(notes, f"file {safe}", exc)
            continue
        written.append(safe)
    return written
