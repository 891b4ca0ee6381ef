"""mrff: multirate feedforward perfect tracking control for MIMO motion systems."""

from mrff import errors
from mrff import models
from mrff.errors import MRFFError
from mrff.errors import MRFFTypeError
from mrff.errors import MRFFWarning
from mrff.plant import BalancedRealization
from mrff.plant import as_plant
from mrff.plant import balanced_realization
from mrff.plant import invariant_zeros
from mrff.plant import zoh
from mrff.reference import Reference
from mrff.reference import point_to_point
from mrff.signal import FeedforwardSignal
from mrff.multirate import IndexChoice
from mrff.multirate import MultirateFeedforward
from mrff.multirate import admissible_indices
from mrff.simulate import SimulationResult
from mrff.simulate import TrackingErrors
from mrff.simulate import simulate
from mrff.simulate import tracking_errors
from mrff.state_trajectory import StateTrajectory
from mrff.state_trajectory import state_trajectory
from mrff.files import read_design_file
from mrff.files import read_feedforward
from mrff.files import read_plant
from mrff.files import read_reference_csv
from mrff.files import write_feedforward
from mrff.files import write_feedforward_tables
from mrff.files import write_reference_csv
from mrff.feedback import ClosedLoopResult
from mrff.feedback import PIDController
from mrff.feedback import closed_loop
from mrff.feedback import design_pid
from mrff.experiment import ExperimentResult
from mrff.experiment import Perturbation
from mrff.experiment import SweepResult
from mrff.experiment import monte_carlo
from mrff.experiment import run_experiment

__version__ = "0.1.0"
