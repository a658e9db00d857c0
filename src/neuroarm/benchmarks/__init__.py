"""Per-paper speed figures for ``neuroarm bench``; each module exposes ``run(quick) -> dict``."""
