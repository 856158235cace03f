"""pythonfmu slave of the controller component."""

from ..common.slave import RoleSlave
from .model import PumpingCycleController


class ControllerSlave(RoleSlave):
    role = "controller"
    model_class = PumpingCycleController
