"""``python -m neuroarm``: the command line."""

from neuroarm.cli import entry

entry()
