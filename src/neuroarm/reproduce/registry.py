"""Paper reproductions: each registers a function that runs its scenarios and writes a report."""

from __future__ import annotations

from pathlib import Path
from typing import Callable

REPRODUCTIONS: dict[str, Callable[..., Path]] = {}


def register_reproduction(paper_id: str):
    """Decorator: ``fn(out_dir: Path, *, progress=None) -> Path`` (the report it wrote)."""

    def deco(fn):
        REPRODUCTIONS[paper_id] = fn
        return fn

    return deco
