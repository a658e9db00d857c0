"""Function approximators used by the adaptive controllers."""

from neuroarm.approximators.hornn import HORNN  # noqa: F401
