"""What a sweep is: a base problem file, fixed overrides, a grid (product or zip) and starts per point.

A sweep file (``*.sweep.yaml``; the format is documented in ``docs/sweeps.md``)::

    name: haddadin_2011_case_a_velocity        # optional; default the file's stem
    description: ...                           # optional
    sweep:
      problem: ../haddadin_2011_case_a.yaml    # the base problem file, relative to this file
      set: {collocation.intervals: 40}         # fixed overrides of every point (or a list of "k=v")
      grid:                                    # parameter -> values: a list, or a string
        motor.velocity_max: [0.5, 1.0, 2.0]    #   "a,b,c", "linspace(lo,hi,n)", "geomspace(lo,hi,n)",
        joint.stiffness: linspace(50, 200, 4)  #   "range(start,stop[,step])", "radians(20, 45)" (degrees)
      mode: product                            # product (default) | zip
      starts: 1                                # N (with start_key) or a list of override mappings
      start_key: multistart.seed               # the key start k sets to start_first + k
      start_first: 0
      metrics: [deflection_max_reached]        # result metrics copied into sweep.csv and the figure
      point_figures: false                     # each point's own PNG figures (slow; default off)
      verify: true                             # verify each point's kept start (default; false skips it)
      build_once: true                         # re-solve a worker's compiled NLP where the graph is the same
      split_starts: false                      # true: one task per (point, start)
      continuation: false                      # true (3 passes) or {passes: N}: re-solve each point from
                                               #   its grid neighbours' saved solves (springocp.sweep.engine)

Every point is the base file with ``--set`` overrides: the fixed ones, then one value per grid key.
Points are validated and *resolved* here, in the planning process: each override's value is read back
from the validated problem (so ``1`` and ``1.0`` of a float field are the same point), and a point is
identified by the SHA-256 of its resolved overrides (its folder name) and keyed for resuming by that, the
SHA-256 of the base file's bytes and its starts (a finished point given more starts solves only those).
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from springocp.problem import ProblemError
from springocp.problem.overrides import parse_key_path
from springocp.problem.yaml_reader import load_yaml_text, read_yaml_file
from springocp.sweep.guard import safe_name, slug

#: keys of a sweep file's ``sweep:`` block
SWEEP_KEYS = {"problem", "set", "grid", "mode", "starts", "start_key", "start_first", "metrics", "point_figures",
              "verify", "build_once", "split_starts", "continuation"}
#: passes of ``continuation: true``
CONTINUATION_PASSES = 3
#: the most points a sweep grid may have (and values a grid key may take): planning validates every point
MAX_GRID_POINTS = 100_000
_FUNCTION = re.compile(r"^\s*(linspace|geomspace|range|radians)\s*\((.*)\)\s*$")
_PLAIN = re.compile(r"[A-Za-z_][A-Za-z0-9_.\-]*")
_NUMBER = re.compile(r"^[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?$")


# ---------------------------------------------------------------------------------------------- values
def _split_top_level(text: str) -> list[str]:
    """Split at commas outside brackets, braces and quotes: ``1,[2, 3],"a,b"`` -> 3 items."""
    items, depth, quote, start = [], 0, "", 0
    for i, ch in enumerate(text):
        if quote:
            if ch == quote:
                quote = ""
        elif ch in "\"'":
            quote = ch
        elif ch in "[{(":
            depth += 1
        elif ch in "]})":
            depth -= 1
        elif ch == "," and depth == 0:
            items.append(text[start:i])
            start = i + 1
    items.append(text[start:])
    return [item.strip() for item in items]


def parse_scalar(text: str, where: str) -> Any:
    """One value as YAML, except that a number YAML 1.1 reads as a string (``1e-5``) is a number."""
    text = text.strip()
    if not text:
        raise ProblemError(where, "empty value")
    if _NUMBER.match(text):
        return int(text) if re.fullmatch(r"[+-]?\d+", text) else float(text)
    return load_yaml_text(text, where)  # bounded: no alias bombs, duplicate keys or deep nesting


def _numbers(args: str, where: str) -> list[float]:
    out = []
    for item in _split_top_level(args):
        value = parse_scalar(item, where)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ProblemError(where, f"{item!r} is not a number")
        out.append(value)
    return out


def parse_values(spec: Any, where: str) -> list[Any]:
    """The values of one grid parameter: a YAML list, one scalar, or a string ``a,b,c``,
    ``linspace(lo, hi, n)``, ``geomspace(lo, hi, n)`` (both ends included), ``range(start, stop[, step])``
    (Python's, integers, stop excluded) or ``radians(a, b, ...)`` (values in degrees, converted to radians)."""
    if isinstance(spec, list):
        values = [parse_scalar(v, where) if isinstance(v, str) and _NUMBER.match(v.strip()) else v for v in spec]
    elif isinstance(spec, str):
        match = _FUNCTION.match(spec)
        if match:
            name, args = match.groups()
            nums = _numbers(args, where)
            if name == "radians":  # degrees as written, radians as the problem files take them
                values = [math.radians(v) for v in nums]
            elif name == "range":
                if not 1 <= len(nums) <= 3 or not all(isinstance(v, int) for v in nums) or nums[2:] == [0]:
                    raise ProblemError(where, "range(start, stop[, step]) takes integers (step not 0)")
                values = list(_capped(range(*nums), where))
            else:
                if len(nums) != 3 or not float(nums[2]).is_integer() or nums[2] < 1:
                    raise ProblemError(where, f"{name}(lo, hi, n) takes two numbers and a count n ≥ 1")
                _check_count(nums[2], where)
                lo, hi, n = float(nums[0]), float(nums[1]), int(nums[2])
                if name == "geomspace" and (lo <= 0 or hi <= 0):
                    raise ProblemError(where, "geomspace needs positive ends")
                values = [_spaced(name, lo, hi, n, k) for k in range(n)]
        else:
            values = [parse_scalar(item, where) for item in _split_top_level(spec)]
    else:
        values = [spec]
    if not values:
        raise ProblemError(where, "no values")
    return _capped(values, where)


def _capped(values, where: str):
    """``values`` (a list or range) when it has at most :data:`MAX_GRID_POINTS` items, else ProblemError."""
    try:
        count = len(values)
    except OverflowError:  # a range longer than sys.maxsize
        count = math.inf
    _check_count(count, where)
    return values


def _check_count(count: float, where: str) -> None:
    if count > MAX_GRID_POINTS:
        shown = f"{int(count):,}" if math.isfinite(count) else "too many"
        raise ProblemError(where, f"{shown} values, more than a sweep's {MAX_GRID_POINTS:,} points")


def _spaced(name: str, lo: float, hi: float, n: int, k: int) -> float:
    """Point k of n of a linspace/geomspace, ends exact (as numpy's)."""
    if n == 1:
        return lo
    if k == n - 1:
        return hi
    if name == "linspace":
        return lo + (hi - lo) * k / (n - 1)
    return float(math.exp(math.log(lo) + (math.log(hi) - math.log(lo)) * k / (n - 1)))


def format_value(value: Any) -> str:
    """A value as the YAML text of a ``--set`` override that reads back to the same value (floats
    round-trip exactly; ``1e-05`` is written ``1.0e-05``, which YAML 1.1 reads as a float)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        text = repr(value)
        if "e" in text:
            mantissa, exponent = text.split("e")
            if "." not in mantissa:
                mantissa += ".0"
            text = f"{mantissa}e{exponent}"
        return text
    if isinstance(value, str):
        if _PLAIN.fullmatch(value) and yaml.safe_load(value) == value:
            return value  # a plain scalar YAML reads back as this string (not "true", "null", "1.5")
        return json.dumps(value)  # a double-quoted YAML scalar
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))}: {format_value(v)}" for k, v in value.items()) + "}"
    raise ProblemError("", f"cannot write {value!r} as an override")


def override(key: str, value: Any) -> str:
    """``key=value`` as ``--set`` takes it."""
    return f"{key}={format_value(value)}"


def parse_assignment(text: str, where: str) -> tuple[str, str]:
    """``key=rest`` -> (key, rest), the key path checked."""
    if "=" not in text:
        raise ProblemError(where, f"expected key.path=values, got {text!r}")
    key, rest = text.split("=", 1)
    key = key.strip()
    parse_key_path(key)  # raises on a malformed key
    return key, rest


def _lookup(data: Any, key: str) -> Any:
    """The value at ``key`` in a (validated, dumped) problem mapping; raises KeyError/IndexError/TypeError."""
    node = data
    for part in parse_key_path(key):
        node = node[part]
    return node


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True)


def sha256_text(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()


# ---------------------------------------------------------------------------------------------- spec
@dataclass
class SweepSpec:
    """A sweep, from a sweep file or the command line (values not yet validated against the problem)."""

    problem: str | Path
    grid: dict[str, list[Any]] = field(default_factory=dict)
    fixed: dict[str, Any] = field(default_factory=dict)
    mode: str = "product"
    #: explicit starts, each a mapping key -> value (applied after the point's overrides); [] = one start
    starts: list[dict[str, Any]] = field(default_factory=list)
    start_count: int = 1
    start_key: str | None = None
    start_first: int = 0
    metrics: list[str] = field(default_factory=list)
    point_figures: bool = False
    #: verify each point's kept start (:func:`springocp.workflows.verify`); False skips the verification (a
    #: throughput run: it costs about as much as a solve). Not part of a point's identity
    verify: bool = True
    #: re-solve a compiled solver where a point's NLP graph is one a worker already built (only bounds, start
    #: or parameter values differ; springocp.sweep.point); False rebuilds every NLP. Not part of a point's
    #: identity (the results are the same)
    build_once: bool = True
    #: one task per (point, start), so a point's starts spread over the workers (springocp.sweep.engine);
    #: False: one task per point. Not part of a point's identity
    split_starts: bool = False
    #: continuation passes after the starts (0: off): each point re-solved from every finished, successful
    #: grid neighbour's saved solves (springocp.sweep.engine). Not part of a point's identity
    continuation: int = 0
    name: str = ""
    description: str = ""
    source: str = ""  # the sweep file, if any

    def size(self) -> int:
        """The grid's points (before duplicates are dropped); ProblemError keyed ``sweep.grid.<key>`` (the key
        with the most values) above :data:`MAX_GRID_POINTS`."""
        lengths = {k: len(v) for k, v in self.grid.items()}
        count = (min(lengths.values()) if self.mode == "zip" else math.prod(lengths.values())) if lengths else 1
        if count > MAX_GRID_POINTS:
            key = max(lengths, key=lengths.get)
            sizes = " × ".join(f"{k}: {n}" for k, n in lengths.items())
            raise ProblemError(f"sweep.grid.{key}", f"{count:,} points ({sizes}), more than {MAX_GRID_POINTS:,}: "
                                                    f"give {key} fewer values")
        return count

    def combinations(self) -> list[dict[str, Any]]:
        """The grid's parameter assignments, in order (product: the first key varies slowest); refuses a grid
        of more than :data:`MAX_GRID_POINTS` points (:meth:`size`)."""
        keys = list(self.grid)
        self.size()
        if not keys:
            return [{}]
        if self.mode == "zip":
            lengths = {k: len(v) for k, v in self.grid.items()}
            if len(set(lengths.values())) != 1:
                raise ProblemError("--zip", "zipped parameters need the same number of values: "
                                   + ", ".join(f"{k} has {n}" for k, n in lengths.items()))
            return [dict(zip(keys, values)) for values in zip(*self.grid.values())]
        return [dict(zip(keys, values)) for values in itertools.product(*self.grid.values())]

    def start_overrides(self, resolved_base: dict) -> list[list[str]]:
        """The extra overrides of each start (``[[]]``: one start, the point as it is)."""
        if self.starts:
            return [[override(k, v) for k, v in start.items()] for start in self.starts]
        if self.start_count <= 1:
            return [[]]
        key = self.start_key
        if key is None:
            if resolved_base.get("kind") == "spindle_cycle":  # its own multi-start: one seed per start
                key = "multistart.seed"
            elif isinstance(resolved_base.get("multistart"), dict):  # start k of the generic multi-start
                key = "multistart.only"
            else:
                raise ProblemError("--starts", "several starts need --start-key (the key start k sets to "
                                   "start_first + k), or explicit starts in the sweep file")
        return [[override(key, self.start_first + k)] for k in range(self.start_count)]


def _mapping_or_assignments(value: Any, where: str) -> dict[str, Any]:
    if value is None:
        return {}
    if isinstance(value, dict):
        return {str(k): v for k, v in value.items()}
    if isinstance(value, list):
        out = {}
        for item in value:
            if not isinstance(item, str):
                raise ProblemError(where, "a list of overrides holds key.path=value strings")
            key, text = parse_assignment(item, where)
            out[key] = parse_scalar(text, f"{where}.{key}") if text.strip() else ""
        return out
    raise ProblemError(where, "expected a mapping key.path: value (or a list of key.path=value)")


def read_sweep_file(path: str | Path) -> SweepSpec:
    """Read a ``*.sweep.yaml`` file (top-level ``sweep:`` block, optional ``name`` and ``description``)."""
    path = Path(path)
    data = read_yaml_file(path)  # bounded (springocp.problem.yaml_reader): size, UTF-8, aliases, keys, depth
    if not isinstance(data, dict) or not isinstance(data.get("sweep"), dict):
        raise ProblemError(str(path), "a sweep file has a top-level sweep: mapping")
    for key in data:
        if key not in {"sweep", "name", "description"}:
            raise ProblemError(str(key), "unknown key (a sweep file has sweep, name, description)")
    block = data["sweep"]
    for key in block:
        if key not in SWEEP_KEYS:
            raise ProblemError(f"sweep.{key}", "unknown key; one of " + ", ".join(sorted(SWEEP_KEYS)))
    if not isinstance(block.get("problem"), str):
        raise ProblemError("sweep.problem", "required: the base problem file (relative to this file)")
    problem = Path(block["problem"])
    if not problem.is_absolute():
        problem = path.resolve().parent / problem
    grid_in = block.get("grid") or {}
    if not isinstance(grid_in, dict):
        raise ProblemError("sweep.grid", "expected a mapping key.path: values")
    grid = {}
    for key, values in grid_in.items():
        parse_key_path(str(key))
        grid[str(key)] = parse_values(values, f"sweep.grid.{key}")
    mode = block.get("mode", "product")
    if mode not in ("product", "zip"):
        raise ProblemError("sweep.mode", "product or zip")
    spec = SweepSpec(problem=problem, grid=grid, fixed=_mapping_or_assignments(block.get("set"), "sweep.set"),
                     mode=mode, name=_sweep_name(data.get("name"), path),
                     description=str(data.get("description") or ""), source=str(path))
    starts = block.get("starts", 1)
    if isinstance(starts, list):
        spec.starts = [_mapping_or_assignments(s, f"sweep.starts[{k}]") for k, s in enumerate(starts)]
        if not spec.starts:
            raise ProblemError("sweep.starts", "an empty list; give at least one start (or a count)")
    elif isinstance(starts, int) and not isinstance(starts, bool) and starts >= 1:
        spec.start_count = starts
    else:
        raise ProblemError("sweep.starts", "a count ≥ 1 or a list of override mappings")
    if block.get("start_key") is not None:
        spec.start_key = str(block["start_key"])
        parse_key_path(spec.start_key)
    first = block.get("start_first", 0)
    if not isinstance(first, int) or isinstance(first, bool):
        raise ProblemError("sweep.start_first", "an integer")
    spec.start_first = first
    metrics = block.get("metrics") or []
    if not isinstance(metrics, list) or not all(isinstance(m, str) for m in metrics):
        raise ProblemError("sweep.metrics", "a list of metric names")
    spec.metrics = list(metrics)
    for name in ("point_figures", "verify", "build_once", "split_starts"):  # true/false keys, SweepSpec defaults
        value = block.get(name, getattr(SweepSpec, name))
        if not isinstance(value, bool):
            raise ProblemError(f"sweep.{name}", "true or false")
        setattr(spec, name, value)
    spec.continuation = parse_continuation(block.get("continuation", False), "sweep.continuation")
    if spec.split_starts and spec.point_figures:
        raise ProblemError("sweep.split_starts", "point figures are written by one task per point: drop "
                                                 "point_figures or split_starts")
    return spec


def _sweep_name(given: Any, path: Path) -> str:
    """A sweep file's ``name:`` (a safe file name: it names ``out/<name>``; refused keyed ``name`` otherwise),
    else the file's name without ``.sweep.yaml``, made safe (:func:`springocp.sweep.guard.slug`)."""
    if given is None or given == "":
        return slug(path.name.removesuffix(".yaml").removesuffix(".sweep"))
    if not isinstance(given, str):
        raise ProblemError("name", "a text: the sweep's name (letters, digits, '_', '.', '-')")
    return safe_name(given, "name")


def parse_continuation(value: Any, where: str) -> int:
    """``continuation:`` -> passes: false/0 -> 0, true -> :data:`CONTINUATION_PASSES`, ``{passes: N}`` or N -> N."""
    if isinstance(value, dict):
        unknown = set(value) - {"passes"}
        if unknown:
            raise ProblemError(f"{where}.{sorted(unknown)[0]}", "unknown key (continuation takes passes)")
        value = value.get("passes", CONTINUATION_PASSES)
    if isinstance(value, bool):
        return CONTINUATION_PASSES if value else 0
    if isinstance(value, int) and value >= 0:
        return value
    raise ProblemError(where, "true, false, a number of passes ≥ 0 or {passes: N}")


def is_sweep_file(path: str | Path) -> bool:
    """Does the YAML file have a top-level ``sweep:`` block (else it is a problem file)? Read with the bounded
    reader: a file it refuses (too large, an alias bomb, not UTF-8, ...) raises its keyed ProblemError."""
    data = read_yaml_file(path)
    return isinstance(data, dict) and "sweep" in data


def add_cli_grid(spec: SweepSpec, grids: list[str], sets: list[str]) -> None:
    """Merge ``--grid key=values`` (replacing a file's grid entry of the same key, else appended) and
    ``--set key=value`` (fixed overrides) into ``spec``."""
    for text in grids:
        key, values = parse_assignment(text, f"--grid {text}")
        spec.grid[key] = parse_values(values, f"--grid {key}")
    for text in sets:
        key, value = parse_assignment(text, f"--set {text}")
        spec.fixed[key] = parse_scalar(value, f"--set {key}") if value.strip() else ""


# ---------------------------------------------------------------------------------------------- points
@dataclass
class Point:
    """One point of a sweep: its parameters, overrides, starts, identity (``id``) and resume ``key``."""

    index: int
    parameters: dict[str, Any]  # grid key -> resolved value
    overrides: list[str]  # fixed + grid overrides, resolved, as given to load_problem
    starts: list[list[str]]  # extra overrides of each start
    id: str  # SHA-256 of the resolved overrides: the folder name (starts added later keep it)
    key: str  # SHA-256 of id, the base file's SHA-256 and the starts: what a finished point must carry to be skipped

    @property
    def folder(self) -> str:
        """The point's folder under ``<out>/points/``."""
        return self.id[:16]

    def label(self) -> str:
        """``k=v k2=v2`` for log lines."""
        return " ".join(f"{k}={format_value(v)}" for k, v in self.parameters.items()) or "(base)"


@dataclass
class Plan:
    """The points of a sweep, validated against its base problem."""

    spec: SweepSpec
    problem_path: Path
    base_sha256: str
    kind: str
    points: list[Point]
    duplicates: int = 0  # grid combinations that resolved to an earlier point

    @property
    def keys(self) -> list[str]:
        return list(self.spec.grid)

    def neighbours(self) -> dict[str, list[Point]]:
        """Point id -> its grid neighbours, in plan order: a product grid's points one step away in one key
        (the others equal; steps counted over the key's distinct resolved values, in grid order), a zip
        grid's previous and next point."""
        if self.spec.mode == "zip":
            return {p.id: [q for q in (self.points[i - 1] if i else None,
                                       self.points[i + 1] if i + 1 < len(self.points) else None) if q]
                    for i, p in enumerate(self.points)}
        keys = self.keys
        levels = {k: list(dict.fromkeys(format_value(p.parameters[k]) for p in self.points)) for k in keys}
        position = {p.id: tuple(levels[k].index(format_value(p.parameters[k])) for k in keys) for p in self.points}
        at = {position[p.id]: p for p in self.points}
        out: dict[str, list[Point]] = {}
        for p in self.points:
            here = position[p.id]
            near = [at.get(here[:i] + (here[i] + step,) + here[i + 1:]) for i in range(len(keys)) for step in (-1, 1)]
            out[p.id] = sorted((q for q in near if q is not None), key=lambda q: q.index)
        return out


def plan_sweep(spec: SweepSpec) -> Plan:
    """Validate every point (and start) of ``spec`` against its base problem and resolve its overrides.

    Raises :class:`ProblemError` on bad input, naming the point (``sweep point k (...): key: message``).
    """
    from springocp.problem import read_problem_data, validate_problem
    from springocp.report.provenance import file_sha256

    if spec.name:
        safe_name(spec.name, "name")
    spec.size()  # before any point is validated
    path = Path(spec.problem).resolve()
    base_sha = file_sha256(path)
    raw = read_problem_data(path)  # raises "file not found" etc.
    base = validate_problem(copy.deepcopy(raw), source=path)
    base_dump = base.model_dump(mode="json")
    from springocp.problem.overrides import apply_override

    def validate(assignments: list[str], label: str):
        data = copy.deepcopy(raw)
        try:
            for a in assignments:
                apply_override(data, a)
            return validate_problem(data, source=path)
        except ProblemError as exc:
            raise ProblemError(f"sweep point {label}: {exc.path}" if exc.path else f"sweep point {label}",
                               exc.message) from None

    points: list[Point] = []
    seen: set[str] = set()
    duplicates = 0
    starts_cache: list[list[str]] | None = None
    for combo in spec.combinations():
        assignment = {**spec.fixed, **combo}  # a grid key replaces a fixed one
        given = [override(k, v) for k, v in assignment.items()]
        label = " ".join(given) or "(base)"
        problem = validate(given, label)
        dump = problem.model_dump(mode="json")
        resolved = {}
        for key, value in assignment.items():
            try:
                resolved[key] = _lookup(dump, key)
            except (KeyError, IndexError, TypeError):
                resolved[key] = value  # a key the dump does not show as such (e.g. an alias): as given
        overrides = [override(k, v) for k, v in resolved.items()]
        if starts_cache is None:
            starts_cache = spec.start_overrides(base_dump)
        for start in starts_cache if len(starts_cache) > 1 or starts_cache[0] else []:
            validate(overrides + start, f"{label} start {' '.join(start)}")
        ident = sha256_text(_canonical({"overrides": dict(sorted(resolved.items()))}))
        if ident in seen:
            duplicates += 1
            continue
        seen.add(ident)
        key = sha256_text(f"{ident}:{base_sha}:{_canonical(starts_cache)}")
        points.append(Point(index=len(points), parameters={k: resolved[k] for k in combo}, overrides=overrides,
                            starts=starts_cache, id=ident, key=key))
    return Plan(spec=spec, problem_path=path, base_sha256=base_sha, kind=base.kind, points=points,
                duplicates=duplicates)
