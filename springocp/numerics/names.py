"""Names for CasADi functions made from user text (joint, frame and term names of a problem file)."""

from __future__ import annotations

import re

__all__ = ["casadi_name"]

_RESERVED = {"null", "jac", "hess"}


def casadi_name(text: str, fallback: str = "f") -> str:
    """A valid CasADi function name for ``text``: CasADi accepts a letter followed by letters, digits and
    non-consecutive underscores, and not the keywords ``null``, ``jac``, ``hess`` (``Function::Function``
    raises otherwise). Every other character becomes an underscore (``psi_elbow-pitch`` ->
    ``psi_elbow_pitch``); a name that does not start with a letter gets ``fallback`` before it. The map
    is not injective: the names are labels (in error messages and generated code), never keys."""
    name = re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9]", "_", str(text))).strip("_")
    if not name or not name[0].isalpha() or name in _RESERVED:
        name = f"{fallback}_{name}".rstrip("_")
    return name
