"""Results on disk: ``result.json`` (stable field names), ``arrays.npz`` and PNG figures."""

from springocp.report.result import RESULT_FILE, Result, invalidate_result, write_json_atomic

__all__ = ["RESULT_FILE", "Result", "invalidate_result", "write_json_atomic"]
