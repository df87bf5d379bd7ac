"""One builder per equation block of the MPC for tracking, paper eqs. (7a)-(7h) and (8).

The QP (:mod:`.qp`) is ``min ½ zᵀPz + qᵀz  s.t.  l <= A z <= u`` over the scaled variables
``z = [x_0..x_N, u_0..u_{N-1}, θ, s_nz (N), s_rate, s_nz_steady, t_offset]``
(:class:`VariableLayout`). Its vectors are affine in the parameter vector ``p``
(:class:`ParameterLayout`): ``q = q_0 + G_q [w; ν]``, ``l = l_0 + G_l p``, ``u = u_0 + G_u p``.

Cost (7a) with (8), as ``Σ rᵀWr`` with residuals ``r = E z - F w - g ν``
(:class:`~.layout.CostTerm`), each term a builder (module, builder: residual, weight;
equation)::

    cost        state_tracking       x_k - x_s (Q, k < N; P at k = N)            (8), (7a)
    cost        input_tracking       u_k - u_s (R)                               (8)
    cost        offset_cost          (nz_s - ν)/σ (ρ1)                           (8)
    cost        allocation_cost      Π δ_eff,s (w_a), package doc of mpc         added
    cost        input_rate_cost      u_k - u_{k-1}, u_{-1} = u_prev (S)          added
    slacks      slack_penalties      linear and quadratic slack penalties, ρ1e t (7f), added

Constraints, one :class:`~.layout.RowBlock` per builder, in row order
(:data:`CONSTRAINT_BUILDERS`; module, builder: "row_layout name": rows; equation)::

    prediction  initial_state          "initial": x_0 = x_init                        (7h)
    prediction  dynamics               "dynamics": x_{k+1} = A x_k + B u_k + A_w w    (7b)
    trajectory  effective_positions    "position": travel on pos_k + d_δ, hard         (7d)
    trajectory  commands               "command": travel (or command bounds) on u_k    (7d)
    trajectory  rates                  "rate_upper/lower": soft, one shared slack      (7d)
    trajectory  command_rates          "command_rate": |u_k - u_{k-1}| <= r Ts, hard   (7d), added
    trajectory  load_factor            "nz_upper/lower": soft, slack per stage         (7d)
    slacks      slacks_nonnegative     "slack": s >= 0, t >= 0                         (7f)
    reference   reference_positions    "reference_position": g_θ on δ_eff,s            (7e)
    reference   reference_commands     "reference_command": travel (or g_θ) on u_s     (7e)
    reference   reference_load_factor  "reference_nz_upper/lower": tightened, soft     (7e)
    reference   offset_epigraph        "offset_upper/lower": t >= |nz_s - ν|/σ         (8), exact

The layouts and the two return types live in :mod:`.layout`.

(7c) and (7g), the steady-state maps ``[x_s; u_s] = M_θ θ + L_d w``,
``ŷ_s = N_θ θ + N_d w``, are substituted into these blocks
(:class:`~ftmpc.control.mpc.problem.TrackingProblem`). Every builder is pure: problem data
and layouts in, matrices out.
"""

from ftmpc.control.mpc.blocks.cost import (
    allocation_cost,
    input_rate_cost,
    input_tracking,
    offset_cost,
    state_tracking,
)
from ftmpc.control.mpc.blocks.layout import (
    CostTerm,
    ParameterLayout,
    RowBlock,
    VariableLayout,
    slack_unit,
    zeros_g,
)
from ftmpc.control.mpc.blocks.prediction import dynamics, initial_state
from ftmpc.control.mpc.blocks.reference import (
    offset_epigraph,
    reference_commands,
    reference_load_factor,
    reference_positions,
)
from ftmpc.control.mpc.blocks.slacks import slack_penalties, slacks_nonnegative
from ftmpc.control.mpc.blocks.trajectory import (
    command_rates,
    commands,
    effective_positions,
    load_factor,
    rates,
)

CONSTRAINT_BUILDERS = (
    initial_state,
    dynamics,
    effective_positions,
    commands,
    rates,
    command_rates,
    load_factor,
    slacks_nonnegative,
    reference_positions,
    reference_commands,
    reference_load_factor,
    offset_epigraph,
)
"""The constraint builders in row order."""

COST_BUILDERS = (state_tracking, input_tracking, offset_cost, allocation_cost, input_rate_cost)
"""The cost terms in residual order (then :func:`slack_penalties`)."""

__all__ = [
    "CONSTRAINT_BUILDERS",
    "COST_BUILDERS",
    "CostTerm",
    "ParameterLayout",
    "RowBlock",
    "VariableLayout",
    "allocation_cost",
    "command_rates",
    "commands",
    "dynamics",
    "effective_positions",
    "initial_state",
    "input_rate_cost",
    "input_tracking",
    "load_factor",
    "offset_cost",
    "offset_epigraph",
    "rates",
    "reference_commands",
    "reference_load_factor",
    "reference_positions",
    "slack_penalties",
    "slack_unit",
    "slacks_nonnegative",
    "state_tracking",
    "zeros_g",
]
