"""The paper's controller (SPEC 7b). So far it holds the MPC for tracking
(:mod:`ftmpc.control.mpc`); prediction, estimation, fault detection, the supervisor and the
controller follow when an issue rewrites them."""
