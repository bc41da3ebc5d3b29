"""Pinocchio's model of a URDF checked by :func:`springocp.formats.urdf.read_urdf` (re-exported here).

:func:`build_model` builds the ``pinocchio.Model`` from the checked bytes (no second read of the file)
with stderr captured: anything urdfdom still prints, or any error it raises, becomes a :class:`UrdfError`,
never a line printed and ignored. Mimic joints are returned by :func:`read_urdf` so that the caller can
lock them (:meth:`springocp.model.robot.Robot.from_urdf`).
"""

from __future__ import annotations

import os
import re
import sys
import tempfile

from springocp.formats.urdf import (  # noqa: F401 - re-exported: the model layer's URDF interface
    MAX_BYTES,
    MAX_LINKS,
    MOVING_TYPES,
    SUPPORTED_TYPES,
    MimicJoint,
    UrdfError,
    UrdfFile,
    read_urdf,
)


# --- building -----------------------------------------------------------------------------------------
def build_model(urdf: UrdfFile):
    """The ``pinocchio.Model`` of a checked URDF, built from its bytes with stderr captured (mimic joints
    as free joints: the caller locks them). Whatever urdfdom prints or raises is a :class:`UrdfError`."""
    import pinocchio as pin

    text = urdf.data.decode("utf-8")
    with _captured_stderr() as captured:
        try:
            model = pin.buildModelFromXML(text)
            failure = None
        except (ValueError, RuntimeError) as exc:
            model, failure = None, exc
    printed = " ".join(line.strip() for line in captured.text.splitlines() if line.strip())
    printed = re.sub(r"\s*at line \d+ in \S+", "", printed)  # urdfdom's source location
    if failure is not None or printed:
        detail = printed or str(failure)
        raise UrdfError(f"Pinocchio's URDF parser refused or changed it: {detail[:400]}")
    return model


class _Captured:
    text = ""


class _captured_stderr:
    """File descriptor 2 redirected to a temporary file for the block (urdfdom writes there from C++)."""

    def __enter__(self) -> _Captured:
        self.result = _Captured()
        sys.stderr.flush()
        self.saved = os.dup(2)
        self.tmp = tempfile.TemporaryFile()
        os.dup2(self.tmp.fileno(), 2)
        return self.result

    def __exit__(self, *exc) -> None:
        sys.stderr.flush()
        os.dup2(self.saved, 2)
        os.close(self.saved)
        self.tmp.seek(0)
        self.result.text = self.tmp.read(64 * 1024).decode("utf-8", errors="replace")
        self.tmp.close()
