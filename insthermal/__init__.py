"""insthermal — temperature compensation of fibre-optic gyros.

A Gaussian RBF network maps temperature to gyro bias per axis (Yang, Xu & Xu 2010);
an error-state EKF estimates what the network leaves behind. SI units and radians
inside; deg/h, degrees and °C only at the edges.
"""

from insthermal.model import ExtrapolationWarning, ThermalBiasModel
from insthermal.rbf import RBFNetwork

__all__ = ["ThermalBiasModel", "RBFNetwork", "ExtrapolationWarning"]
__version__ = "0.1.0"
