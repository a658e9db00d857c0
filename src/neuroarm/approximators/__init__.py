"""Function approximators used by the adaptive controllers."""

from neuroarm.approximators.cmac import CMAC  # noqa: F401
