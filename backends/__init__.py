"""saypaint's back ends: each module registers one target (simulated canvas, arm, gantry, cable
robot), and log_topics the channels back-end results appear on in the job file."""
from . import arm, cable, gcode, log_topics, sim  # noqa: F401
