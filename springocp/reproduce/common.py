"""Shared pieces of the paper reproductions: where problem files are, markdown tables, JSON output."""

from __future__ import annotations

from pathlib import Path

from springocp.report.result import write_json_atomic

PROBLEMS_DIR = Path(__file__).resolve().parents[2] / "problems"


def problem_path(name: str) -> Path:
    """A shipped problem file (``problems/<name>.yaml`` in the source tree)."""
    path = PROBLEMS_DIR / f"{name}.yaml"
    if not path.is_file():
        raise FileNotFoundError(f"problem file {path} not found (run from a source checkout)")
    return path


def markdown_table(header: list[str], rows: list[list], floatfmt: str = ".4g") -> str:
    """A GitHub-flavoured markdown table; floats formatted with ``floatfmt``."""

    def cell(v):
        if isinstance(v, float):
            return format(v, floatfmt)
        return "" if v is None else str(v)

    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def write_table(out_dir: Path, stem: str, markdown: str, payload: dict) -> None:
    """``<stem>.md`` and ``<stem>.json`` side by side (JSON written atomically)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / f"{stem}.md").write_text(markdown)
    write_json_atomic(out_dir / f"{stem}.json", payload)
