"""ftmpc: fault-tolerant MPC for tracking with active diagnosis of elevator jamming.

Implements Ferranti et al., "Fault-Tolerant Reference Generation for Model Predictive
Control with Active Diagnosis of Elevator Jamming Faults", on a nonlinear JSBSim A320
with four split elevators (package :mod:`aircraft`) and its linearization (:mod:`trim`).
"""

__version__ = "0.1.0"
