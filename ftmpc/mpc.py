"""Moved to :mod:`ftmpc.control.mpc` (a package: problem, QP blocks, backends, step).

This shim re-exports the public names for branches written against the old module; new
code imports from :mod:`ftmpc.control.mpc`. It will be removed.
"""

from ftmpc.control.mpc import *  # noqa: F403
from ftmpc.control.mpc import __all__  # noqa: F401
