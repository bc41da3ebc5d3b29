"""Shared pieces of the paper reproductions: where problem files are, markdown tables, JSON output.

Every file a reproduction writes goes through a temporary file renamed into place (mode 0644, folders
0755: :func:`springocp.report.result.write_atomic`), like ``solve``'s results: an interrupted reproduction
never leaves a half-written table or figure.
"""

from __future__ import annotations

from pathlib import Path

from springocp.report.result import make_dirs, write_atomic, write_json_atomic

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


def write_text_atomic(path: Path, text: str) -> None:
    """``path`` holding ``text`` (UTF-8), written atomically (mode 0644)."""
    write_atomic(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def save_figure(fig, path: Path) -> None:
    """A matplotlib figure saved to ``path`` atomically (PNG at 110 dpi, tight), then closed."""
    import matplotlib.pyplot as plt

    try:
        write_atomic(path, lambda tmp: fig.savefig(tmp, dpi=110, bbox_inches="tight"), suffix=Path(path).suffix)
    finally:
        plt.close(fig)


def write_table(out_dir: Path, stem: str, markdown: str, payload: dict) -> None:
    """``<stem>.md`` and ``<stem>.json`` side by side, each written atomically."""
    make_dirs(out_dir)
    write_text_atomic(out_dir / f"{stem}.md", markdown)
    write_json_atomic(out_dir / f"{stem}.json", payload)
