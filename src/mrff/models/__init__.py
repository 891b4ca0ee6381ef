"""Plant models of motion stages."""

from mrff.models.two_dof import TwoDofStage
from mrff.models.two_dof import mass_spring_damper_plant
