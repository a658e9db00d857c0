"""Function approximators shared by the adaptive controllers (numpy reference forms plus
scalar compiled helpers the controller kernels call)."""

from neuroarm.approximators.cmac import CMAC
from neuroarm.approximators.fourier import FourierBasis, fourier_term
from neuroarm.approximators.hornn import HORNN
from neuroarm.approximators.mlp import MLP, sigmoid_and_slope

__all__ = ["CMAC", "FourierBasis", "fourier_term", "HORNN", "MLP", "sigmoid_and_slope"]
