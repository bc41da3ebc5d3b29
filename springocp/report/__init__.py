"""Results on disk: ``result.json`` (stable field names), ``arrays.npz`` and PNG figures, all mode 0644."""

from springocp.report.provenance import problem_provenance, versions
from springocp.report.result import (
    FILE_MODE,
    RESULT_FILE,
    Result,
    invalidate_result,
    write_atomic,
    write_json_atomic,
)

__all__ = ["FILE_MODE", "RESULT_FILE", "Result", "invalidate_result", "problem_provenance", "versions",
           "write_atomic", "write_json_atomic"]
