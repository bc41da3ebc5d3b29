"""A bounded YAML reader for untrusted input: problem files, sweep files and ``--set`` values.

PyYAML's ``safe_load`` builds no Python objects beyond plain data, but it still expands aliases without
limit (a 600-byte "billion laughs" file grows past a GiB), follows a recursive alias into a structure
that later code recurses into until the interpreter crashes, lets a duplicate key silently overwrite
the first one, and recurses once per nesting level. This reader composes the node graph first and
refuses, before any Python object is built:

- a file larger than :data:`MAX_BYTES`, or bytes that are not UTF-8 (the line of the first bad byte);
- nesting deeper than :data:`MAX_DEPTH` (PyYAML's composer recurses once per level: deeper than Python's
  recursion limit allows is refused as well, never a crash);
- more than :data:`MAX_NODES` nodes once every alias is expanded (a node reached through an alias counts
  each time it is reached), and any alias that refers to a node containing itself;
- a mapping key given twice (the line of the second);
- a string that is not valid Unicode (a lone surrogate written as an escape, ``"\\ud800"``).

Every refusal is a :class:`~springocp.problem.errors.ProblemError` keyed by the file (or ``--set KEY``)
with the line, so the CLI prints one line and exits 2.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from springocp.formats.text import UnreadableText, read_utf8
from springocp.problem.errors import ProblemError

__all__ = ["MAX_BYTES", "MAX_DEPTH", "MAX_NODES", "load_yaml_text", "read_yaml_file"]

#: the largest problem or sweep file read (the shipped ones are below 12 KiB)
MAX_BYTES = 4 * 1024 * 1024
#: deepest nesting of flow or block collections (the shipped files nest 6 levels)
MAX_DEPTH = 64
#: scalar and collection nodes after alias expansion (the shipped files have fewer than 2,000)
MAX_NODES = 200_000


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, reading ``1e-5`` as the number YAML 1.2 (and every user) means: YAML 1.1
    needs a dot (``1.0e-5``) and otherwise yields the string "1e-5", which the schema refuses where a
    number belongs."""


_Loader.add_implicit_resolver("tag:yaml.org,2002:float",
                              re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
                              list("-+0123456789"))


def _line(mark) -> str:
    return f"line {mark.line + 1}" if mark is not None else "?"


def _check_graph(root: yaml.Node, where: str) -> None:
    """Count nodes with aliases expanded (a shared node counts once per path to it), refuse nesting beyond
    :data:`MAX_DEPTH`, a node that contains itself and duplicate mapping keys. Iterative: no recursion."""
    count = 0
    # (node, ancestors on the path as ids); ancestors only grow along one path, so a cycle is seen
    stack: list[tuple[yaml.Node, frozenset]] = [(root, frozenset())]
    while stack:
        node, ancestors = stack.pop()
        count += 1
        if len(ancestors) > MAX_DEPTH:
            raise ProblemError(where, f"nesting deeper than {MAX_DEPTH} levels at {_line(node.start_mark)}")
        if count > MAX_NODES:
            raise ProblemError(where, f"more than {MAX_NODES} values once aliases are expanded "
                                      f"(an alias bomb?) near {_line(node.start_mark)}")
        if isinstance(node, yaml.ScalarNode):
            try:
                node.value.encode("utf-8")
            except UnicodeEncodeError:  # a lone surrogate from an escape such as "\ud800"
                raise ProblemError(where, f"a string that is not valid Unicode at {_line(node.start_mark)}") from None
            continue
        if id(node) in ancestors:
            raise ProblemError(where, f"a recursive alias (a value that contains itself) at {_line(node.start_mark)}")
        inner = ancestors | {id(node)}
        if isinstance(node, yaml.SequenceNode):
            stack.extend((child, inner) for child in node.value)
        elif isinstance(node, yaml.MappingNode):
            seen: set = set()
            for key, value in node.value:
                if isinstance(key, yaml.ScalarNode):
                    if key.tag == "tag:yaml.org,2002:merge" or key.value == "<<":
                        pass  # merge keys may repeat by design
                    elif key.value in seen:
                        raise ProblemError(where, f"key {key.value!r} given twice ({_line(key.start_mark)})")
                    seen.add(key.value)
                stack.append((key, inner))
                stack.append((value, inner))


def load_yaml_text(text: str, where: str) -> Any:
    """Parse ``text`` as YAML within the bounds above; ``where`` keys every error (a path or ``--set KEY``).

    Only YAML's plain data types are built (``yaml.SafeLoader``, numbers as in YAML 1.2): a ``!!python`` tag
    is an error.
    """
    if len(text.encode("utf-8", errors="surrogatepass")) > MAX_BYTES:
        raise ProblemError(where, f"larger than {MAX_BYTES // (1024 * 1024)} MiB")
    loader = _Loader(text)
    try:
        root = loader.get_single_node()
        if root is None:
            return None
        _check_graph(root, where)
        return loader.construct_document(root)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or exc.__class__.__name__
        raise ProblemError(where, f"invalid YAML{at}: {problem}") from None
    except RecursionError:
        raise ProblemError(where, f"nesting deeper than {MAX_DEPTH} levels") from None
    finally:
        loader.dispose()


def read_yaml_file(path: str | Path) -> Any:
    """Read a UTF-8 file of at most :data:`MAX_BYTES` and parse it with :func:`load_yaml_text`."""
    path = Path(path)
    where = str(path)
    try:
        text = read_utf8(path, MAX_BYTES)
    except UnreadableText as exc:
        raise ProblemError(where, exc.message) from None
    return load_yaml_text(text, where)
