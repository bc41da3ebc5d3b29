"""The one error type of bad input, shared by every layer: a key path and a one-line message.

It lives beside the layers rather than in :mod:`springocp.problem` so that the layers below the schema
(``solve``, ``report``) can name a bad option or a bad result folder without importing the schema
(issue 19: nothing below ``assemble`` imports ``springocp.problem``). :mod:`springocp.problem.errors`
re-exports it: ``springocp.problem.ProblemError`` is this class.
"""

from __future__ import annotations


class ProblemError(ValueError):
    """Invalid problem input, reported as ``key.path: message`` (CLI exit status 2)."""

    def __init__(self, path: str, message: str):
        # one line, whatever the input put into the message (a name with a newline, a cell of a file)
        self.path = " ".join(str(path).splitlines())
        self.message = " ".join(str(message).splitlines())
        path, message = self.path, self.message
        super().__init__(f"{path}: {message}" if path else message)
