"""Paper reproductions: ``springocp reproduce NAME --out DIR``.

Each module exposes ``reproduce(out_dir: Path, quick: bool = False) -> dict`` that writes its tables
(markdown + JSON, the paper's numbers beside ours) and figures into ``out_dir`` and returns a summary.
"""

from __future__ import annotations

import importlib

REPRODUCTIONS: dict[str, str] = {
    "schmit_okada_2013": "springocp.reproduce.schmit_okada_2013",
    "vanderspaa_2019": "springocp.reproduce.vanderspaa_2019",
    "haddadin_2011": "springocp.reproduce.haddadin_2011",
}


def run_reproduction(name: str, out_dir, quick: bool = False) -> dict:
    module = importlib.import_module(REPRODUCTIONS[name])
    return module.reproduce(out_dir, quick=quick)
