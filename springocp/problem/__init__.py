"""Problem files: YAML -> validated, typed problem objects. Knows YAML and pydantic, never CasADi.

Each problem ``kind`` has its own schema module; :data:`KINDS` maps the ``kind:`` key of a file to the
schema class. Every validation error becomes one :class:`ProblemError` line ``key.path: message``.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from springocp.problem.errors import ProblemError, format_path
from springocp.problem.overrides import apply_override
from springocp.problem.size import check_size
from springocp.problem.yaml_reader import read_yaml_file

__all__ = ["KINDS", "ProblemError", "expand_problem", "json_schema", "load_problem", "validate_problem",
           "read_problem_data"]

#: kind -> "module:Class" of its schema (imported lazily so one kind's errors never break another).
KINDS: dict[str, str] = {
    "system": "springocp.problem.system:SystemProblem",
    "multibody_trajectory": "springocp.problem.multibody_trajectory:MultibodyTrajectoryProblem",
    "elastic_joint": "springocp.problem.elastic_joint:ElasticJointProblem",
    "gait_spring": "springocp.problem.gait_spring:GaitSpringProblem",
    "spindle_cycle": "springocp.problem.spindle_cycle:SpindleCycleProblem",
}


def read_problem_data(path: str | Path, overrides: list[str] | None = None) -> dict:
    """Read a YAML file into a mapping (the bounded reader, :mod:`springocp.problem.yaml_reader`) and apply
    ``--set`` overrides."""
    data = read_yaml_file(path)
    if not isinstance(data, dict):
        raise ProblemError(str(path), "a problem file must be a mapping at top level")
    for assignment in overrides or []:
        apply_override(data, assignment)
    return data


def _schema_for(kind: Any):
    if not isinstance(kind, str):
        raise ProblemError("kind", "missing or not a string; one of " + ", ".join(KINDS))
    if kind not in KINDS:
        raise ProblemError("kind", f"unknown kind {kind!r}; one of " + ", ".join(KINDS))
    module, cls = KINDS[kind].split(":")
    return getattr(importlib.import_module(module), cls)


def _error_path(loc: tuple, data: Any) -> str:
    """Key path of a pydantic error, dropping union tags and validator markers not present in the input: a
    name the input lacks is kept only where it ends the path (a missing key), never inside it (a tag such
    as a discriminator value or ``list[float]`` of a union branch)."""
    parts: list = []
    node = data
    for depth, item in enumerate(loc):
        last = depth == len(loc) - 1
        if isinstance(item, int) and isinstance(node, list) and item < len(node):
            parts.append(item)
            node = node[item]
        elif isinstance(item, str) and isinstance(node, dict) and item in node:
            parts.append(item)
            node = node[item]
        elif isinstance(item, str) and not isinstance(node, (dict, list)):
            continue
        elif (last and isinstance(item, str) and isinstance(node, dict) and "[" not in item and "-" not in item
              and item not in _tags(node)):
            parts.append(item)  # a key the input lacks: a missing field's error names it
            node = None
    return format_path(parts)


def _refusal(errors: list[dict], data: Any) -> ProblemError:
    """Every refusal of a file at once, in one line: the first problem, then ``(and N more: ...)``.

    A union field's branches each report an error; they are one problem (grouped by the path up to the
    first union tag), of which the error that follows the input furthest is shown."""
    best: dict[str, tuple[dict, tuple]] = {}
    for err in errors:
        loc = (*err["loc"], *(err.get("ctx") or {}).get("subpath", ()))
        group = _group(loc, data)
        if group not in best or _depth(loc, data) > _depth(best[group][1], data):
            best[group] = (err, loc)
    found = [(_error_path(loc, data), _message(err)) for err, loc in best.values()]
    (path, message), rest = found[0], found[1:]
    if rest:
        shown = "; ".join(f"{p}: {m}" for p, m in rest[:4])
        message += f" (and {len(rest)} more: {shown}{'; ...' if len(rest) > 4 else ''})"
    return ProblemError(path, message)


def _group(loc: tuple, data: Any) -> tuple:
    """``loc`` up to the first name the input lacks that is not the missing key itself (a union tag)."""
    node, out = data, []
    for depth, item in enumerate(loc):
        if isinstance(node, dict) and isinstance(item, str) and item in node:
            node = node[item]
        elif isinstance(node, list) and isinstance(item, int) and item < len(node):
            node = node[item]
        elif depth < len(loc) - 1:
            break
        out.append(item)
    return tuple(out)


def _depth(loc: tuple, data: Any) -> int:
    """How far ``loc`` follows the input (the error of a union's branch that matched the input best)."""
    node, depth = data, 0
    for item in loc:
        if isinstance(node, (list, dict)) and not isinstance(item, bool):
            try:
                node = node[item]
                depth += 1
            except (KeyError, IndexError, TypeError):
                continue
    return depth


def _tags(node: dict) -> set:
    return {str(v) for v in node.values() if isinstance(v, (str, int))}


def _message(err: dict) -> str:
    kind = err["type"]
    if kind == "extra_forbidden" and len(err["loc"]) >= 2 and err["loc"][-2] == "options":
        return ("unknown IPOPT option or not allowed in a problem file (the allowed ones: "
                "`springocp schema`, docs/security.md; none that names a file or a library)")
    if kind == "extra_forbidden":
        return "unknown key"
    if kind == "missing":
        return "required key is missing"
    msg = err["msg"]
    for prefix in ("Value error, ", "Assertion failed, "):
        if msg.startswith(prefix):
            msg = msg[len(prefix) :]
    return msg[:1].lower() + msg[1:]


def validate_problem(data: dict, source: str | Path | None = None):
    """Validate a raw mapping into the problem object of its ``kind``.

    ``source`` (the file path) lets relative paths in the file (URDFs, data) resolve beside it.
    """
    schema = _schema_for(data.get("kind"))
    base_dir = Path(source).resolve().parent if source else Path.cwd()
    try:
        problem = schema.model_validate(data, context={"base_dir": base_dir})
    except ValidationError as exc:
        raise _refusal(exc.errors(), data) from None
    problem._source = str(source) if source else ""
    problem._base_dir = base_dir
    check = getattr(problem, "check_references", None)
    if check is not None:
        check()  # cross-field checks (frame names, windows inside the horizon), raise ProblemError
    check_size(problem)  # nothing is built that would not fit in this machine's memory
    return problem


def load_problem(path: str | Path, overrides: list[str] | None = None):
    """Read, override and validate a problem file. Raises :class:`ProblemError` on any bad input."""
    return validate_problem(read_problem_data(path, overrides), source=path)


def expand_problem(problem) -> dict:
    """The mapping of the one schema (``kind: system``) a preset expands into, validated; for kinds that
    have no expansion yet, the resolved problem (every default filled in)."""
    expand = getattr(problem, "expand", None)
    if expand is None:
        return problem.model_dump(mode="json")
    expanded = validate_problem(expand(), source=problem.source or None)
    return expanded.model_dump(mode="json")


def expanded_mapping(problem) -> dict:
    """``expand_problem(problem)`` with the problem's own ``multistart`` block: the expansion of a preset
    dropped it (``check --expand`` printed starts 1 and provenance recorded seed 0 for ``--starts 3``
    ``multistart.seed=7``; issue 22, defect 15)."""
    mapping = expand_problem(problem)
    multistart = getattr(problem, "multistart", None)
    if multistart is not None and hasattr(multistart, "model_dump"):
        mapping["multistart"] = multistart.model_dump(mode="json")
    return mapping


def json_schema(kind: str = "system") -> dict:
    """The JSON Schema of a problem kind's files (pydantic's), for editors that validate YAML."""
    schema = _schema_for(kind).model_json_schema()
    schema.setdefault("title", f"springocp {kind} problem")
    return schema
