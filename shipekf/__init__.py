"""shipekf: the EKF ship-attitude paper of Nguyen Ha Giang (IJSTATE 2026), executable.

Public API
----------
Scenario, simulate, Simulation, ImuData and the modules ``waves``, ``ship``, ``sensor``,
``conventions``, ``tuning``.  SI units and radians throughout; degrees only in plots and
column names that say so.
"""
from .complementary import run_complementary
from .ekf import AttitudeEKF, run_ekf
from .estimate import Estimate
from .imu_data import ImuData
from .scenario import Scenario
from .sensor import SensorSpec
from .ship import ShipResponse
from .simulate import Simulation, simulate
from .tuning import CfConfig, EkfConfig
from .waves import SeaState

__version__ = "0.1.0"

__all__ = ["Scenario", "SeaState", "ShipResponse", "SensorSpec", "EkfConfig", "CfConfig",
           "ImuData", "Simulation", "simulate", "Estimate", "AttitudeEKF", "run_ekf",
           "run_complementary", "__version__"]
