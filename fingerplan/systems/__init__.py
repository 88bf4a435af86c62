"""Ready-made systems from the thesis and the control literature."""

from fingerplan.systems.hexapod import hexapod
from fingerplan.systems.smooth import brockett_integrator, chained_form, thesis_example3, thesis_example4

__all__ = ["brockett_integrator", "chained_form", "hexapod", "thesis_example3", "thesis_example4"]
