# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # 4. A verification study
#
# The paper's stability argument (section *Stability Analysis*) rests on
# Lemmas 1-5, stated without proofs. `analysis/` checks them on the
# configuration the NMPC really runs; `examples/verify_model.py` writes the
# full report. This tutorial runs small versions of four of its checks:
#
# 1. interval arithmetic, the tool behind every certified bound;
# 2. Lemma 2, the Lipschitz constant $L_f$ of the prediction model: a
#    certified upper bound by intervals against a sampled lower bound;
# 3. Lemma 4, the lower bound of the stage cost, by sampling;
# 4. the vehicle under the NMPC: the quadrotor with its cascaded PID,
#    linearised at hover with Drake's `Linearize`;
#
# and then a small seeded Monte Carlo study of the closed loop, each
# session a row of a table, as `studies/` runs them at scale.

# %%
import dataclasses

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from IPython.display import display
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, Linearize

from analysis.config import VerificationConfig
from analysis.hover import POSITION_AND_YAW, hover_linearization
from analysis.interval import Interval
from analysis.lipschitz import (
    discrete_map_jacobian,
    discrete_map_lipschitz,
    paper_L_f,
    vertex_boxes,
)
from analysis.stage_cost_bounds import check_stage_cost_lower_bound, state_boxes
from studies.sessions import NON_REPRODUCIBLE_FIELDS, RunSession, Session
from systems.cascaded_pid import CascadedPidController
from systems.quadrotor_plant import QuadrotorPlant, QuadrotorState

np.set_printoptions(precision=4, suppress=True)

# %% [markdown]
# ## 1. Interval arithmetic
#
# An `Interval` $[lo, hi]$ stands for every number in it; each operation
# returns an interval that contains every result of the exact operation on
# its members (rounded outwards, so floating point cannot cheat). Bounds
# are *certified* but may be loose: in $x^2 - x$ on $[1, 2]$ the two
# occurrences of $x$ vary independently, so the result $[-1, 3]$ is wider
# than the true range $[0, 2]$. Splitting the box tightens the bound;
# `analysis.lipschitz` splits where the bound is largest (branch and
# bound).

# %%
x = Interval(1.0, 2.0)
print("x^2 - x on [1, 2]:", x * x - x)
bounds = []
for pieces in (1, 2, 4, 16, 64):
    edges = np.linspace(1.0, 2.0, pieces + 1)
    parts = Interval(edges[:-1], edges[1:])
    result = parts * parts - parts
    bounds.append((pieces, result.lo.min(), result.hi.max()))
    print(f"{pieces:3d} pieces: [{result.lo.min():.4f}, {result.hi.max():.4f}]")
samples = np.linspace(1.0, 2.0, 10001)
true_values = samples**2 - samples

# %%
for _, lo, hi in bounds:
    assert lo <= true_values.min() and true_values.max() <= hi
widths = [hi - lo for _, lo, hi in bounds]
assert all(a >= b for a, b in zip(widths, widths[1:], strict=False))
assert widths[-1] - (true_values.max() - true_values.min()) < 0.05

# %% [markdown]
# ## 2. Lemma 2: the Lipschitz constant of the prediction model
#
# Lemma 2 claims that the Euler step $f: [s, \tilde x] \mapsto [s_{k+1},
# \tilde x_{k+1}]$ is Lipschitz with
# $L_f = [2 \max(4(1 + \bar\nu_z dt / z)^2, 4(\bar\omega_z dt)^2)]^{1/2}$.
# On a box (each vertex coordinate within a radius of a nominal polygon,
# each input within its limit) the best constant is $\sup \|J\|_2$, $J$ the
# Jacobian of $f$, which `pydrake.symbolic` derives from the model's own
# Euler step. Two bounds bracket it: any sampled $\|J\|_2$ is a lower bound;
# the spectral norm of the entrywise interval bounds of $|J|$ is a
# certified upper bound.
#
# `VerificationConfig()` is the NMPC's default `MpcConfig` at 10 m depth,
# around a square of circumradius 0.5. Here the report's five boxes are
# checked with 2000 samples and at most 16 sub-boxes each (the report uses
# $10^5$ samples and 512 sub-boxes).

# %%
config = VerificationConfig()
paper = paper_L_f(config.nu_max[2], config.nu_max[5], config.depth, config.dt)
print(f"the paper's L_f = {paper:.4f}")
rows = []
for k, box in enumerate(vertex_boxes(config)):
    bounds = discrete_map_lipschitz(box, samples=2000, seed=k, max_leaves=16)
    rows.append(
        {
            "box": box.name,
            "sampled lower": bounds.lower,
            "certified upper": bounds.upper,
            "paper": bounds.paper,
            "verdict": bounds.verdict().split(":")[0],
        }
    )
lemma2 = pd.DataFrame(rows)
display(lemma2)

# %% [markdown]
# On the smaller box around the desired polygon the paper's constant
# holds: it exceeds even the certified bound. On the wider one the bracket
# contains it (undecided; more sub-boxes would tighten the upper bound).
# Elsewhere the map is steeper than the lemma says: a small polygon, one
# near the image corner, and above all one whose angle feature is near its
# singularity ($x_1 + x_2 - 2\bar x \to 0$, where $\tan a$ blows up).
#
# The sampled lower bound can be reproduced by hand: evaluate the compiled
# symbolic Jacobian at uniform samples of the first box and take spectral
# norms. Every one lies below the certified bound.

# %%
box = vertex_boxes(config)[0]
J, variables = discrete_map_jacobian(
    config.vertex_count, float(box.depth), float(box.dt)
)
lo, hi = box.lower_upper()
points = np.random.default_rng(1).uniform(lo, hi, size=(2000, lo.size))
entries = J({v: points[:, k] for k, v in enumerate(variables)})
jacobians = np.stack(
    [np.stack([np.broadcast_to(e, len(points)) for e in row], -1) for row in entries],
    -2,
)
norms = np.linalg.norm(jacobians, 2, axis=(1, 2))

fig, axes = plt.subplots(1, 2, figsize=(12, 3.6))
axes[0].hist(norms, bins=40)
axes[0].axvline(lemma2["certified upper"][0], color="r", label="certified upper")
axes[0].axvline(paper, color="k", ls="--", label="paper's L_f")
axes[0].set(xlabel="||J||_2", title=f"samples on '{box.name}'")
axes[0].legend()
positions = np.arange(len(lemma2))
axes[1].vlines(positions, lemma2["sampled lower"], lemma2["certified upper"], lw=6)
axes[1].axhline(paper, color="k", ls="--", label="paper's L_f")
axes[1].set_yscale("log")
axes[1].set_xticks(positions, [f"box {k + 1}" for k in positions])
axes[1].set(ylabel="L_f", title="the bracket [lower, upper] on each box")
axes[1].legend(loc="upper left")
plt.tight_layout()
plt.show()

# %%
assert np.all(lemma2["sampled lower"] <= lemma2["certified upper"])
assert norms.max() <= lemma2["certified upper"][0]
assert list(lemma2["verdict"]) == [
    "holds, conservatively",
    "undecided",
    "FAILS",
    "FAILS",
    "FAILS",
]
assert lemma2["sampled lower"].iloc[-1] > 10 * paper  # near the singularity

# %% [markdown]
# ## 3. Lemma 4: a lower bound of the stage cost
#
# Lemma 4 claims $F(\tilde x, \nu) \ge \min(q_i, r_i)\,|\tilde x|^2$. As
# printed, it cannot hold unless $\tilde x_{des} = 0$: at the goal the cost
# is zero while $|\tilde x|^2$ is not. The form that makes sense is in the
# error, $F \ge c\,|\tilde x - \tilde x_{des}|^2$. Sampling states on a box
# inside the barriers' plateau, and twists within their limits:

# %%
checks = [
    check_stage_cost_lower_bound(box, config, samples=5000, seed=0)
    for box in state_boxes(config)
]
lemma4 = pd.DataFrame(
    {
        "box": [check.name for check in checks],
        "c = min(q, r)": [check.c for check in checks],
        "min F - c|x~|^2 (as printed)": [check.paper_margin for check in checks],
        "min F - c|x~ - x~_des|^2": [check.error_margin for check in checks],
    }
)
print("the printed form fails at", checks[0].paper_argmin, "= x~_des")
display(lemma4)

# %%
np.testing.assert_allclose(checks[0].paper_argmin, config.x_desired())
assert all(check.paper_margin < 0 for check in checks)
assert all(check.error_margin >= 0 for check in checks)
assert all(check.feasible_samples == 5000 for check in checks)

# %% [markdown]
# ## 4. The vehicle at hover: `Linearize`
#
# The paper's analysis treats the camera as kinematic; the drone under it
# is a quadrotor with a cascaded PID autopilot. Is that loop stable at
# hover? Build plant + PID with a zero velocity command, let it settle from
# level hover (the integrators find their equilibrium), and linearise the
# closed loop with Drake's `Linearize` at that point. Both systems are
# scalar-generic (`TemplateSystem`), so `Linearize` differentiates them with
# `AutoDiffXd`.

# %%
builder = DiagramBuilder()
plant = builder.AddNamedSystem("quadrotor", QuadrotorPlant())
pid = builder.AddNamedSystem("cascaded_pid", CascadedPidController())
command = builder.AddNamedSystem("velocity_command", ConstantVectorSource(np.zeros(4)))
builder.Connect(command.get_output_port(), pid.get_velocity_command_input_port())
builder.Connect(plant.get_state_output_port(), pid.get_state_input_port())
builder.Connect(
    pid.get_propeller_force_output_port(), plant.get_propeller_force_input_port()
)
hover_loop = builder.Build()

context = hover_loop.CreateDefaultContext()
hover = QuadrotorState(np.zeros(12))
hover.z = 10.0
plant.GetMyMutableContextFromRoot(context).SetContinuousState(hover[:])
Simulator(hover_loop, context).AdvanceTo(20.0)
residual = np.linalg.norm(hover_loop.EvalTimeDerivatives(context).CopyToVector())
linear = Linearize(hover_loop, context, equilibrium_check_tolerance=1e-6)
eigenvalues = np.linalg.eigvals(linear.A())
print(f"|xdot| at the linearisation point: {residual:.2e}")
print("eigenvalues [1/s]:\n", np.sort_complex(eigenvalues))

fig, ax = plt.subplots(figsize=(6, 3.5))
ax.plot(eigenvalues.real, eigenvalues.imag, "x")
ax.axvline(0, color="k", lw=0.5)
ax.set_xscale("symlog", linthresh=1.0)
ax.set(xlabel="Re [1/s]", ylabel="Im [1/s]", title="plant + PID at hover")
plt.show()

# %% [markdown]
# Four eigenvalues are zero: the positions $x, y, z$ and the yaw, which a
# velocity-controlled loop does not feed back. Every other one has a
# negative real part, so the loop is stable at hover. Some can be read off
# the gains: the slowest, $-0.17$, and $-5.83$ are the yaw-rate PI's, the
# roots of $s^2 + k_p s + k_i$ with $k_p = 6$, $k_i = 1$; $-2.5$ and $-3.3$
# are the input shaping of the velocity command (0.4 s and 0.3 s).
# `analysis.hover` does the same (and more: symbolic mass and inertia, and
# a vehicle heavier or lighter than the PID believes).

# %%
zero = np.abs(eigenvalues) < 1e-6
assert residual < 1e-6 and zero.sum() == len(POSITION_AND_YAW)
assert np.all(eigenvalues[~zero].real < -0.1)
gains = pid.gains
for expected in (
    -1 / gains.velocity_shaping_time_constant_xy,
    -1 / gains.velocity_shaping_time_constant_z,
    *np.roots([1.0, gains.rate_kp_yaw, gains.rate_ki_yaw]),
):
    assert np.any(np.isclose(eigenvalues, expected)), expected
study = hover_linearization()
np.testing.assert_allclose(
    np.sort_complex(study.eigenvalues), np.sort_complex(eigenvalues), atol=1e-6
)
assert study.stable

# %% [markdown]
# ## 5. A small Monte Carlo study
#
# A `Session` names one closed-loop run: the diagram (here the free camera
# over a deformable target), the controller, the seed (it seeds the
# target's shape and motion and the camera's noise) and the duration.
# `RunSession` builds the headless diagram, runs it and returns one
# `SessionRow` of metrics: the paper's error metrics over the run's second
# half, in its plots' units, the solve times, the fallbacks. It never
# raises: a failing session is a row with its error. A study is a list of
# sessions; `studies.runner.RunStudy` runs one on a Dask cluster, writing
# each row as it finishes. Four short sessions, in this process:

# %%
sessions = [Session(diagram="deformable", seed=seed, duration=3.0) for seed in range(4)]
rows = [RunSession(session) for session in sessions]
table = pd.DataFrame([dataclasses.asdict(row) for row in rows])
columns = [
    "seed",
    "status",
    "centroid_u",
    "centroid_v",
    "area",
    "angle",
    "valid_fraction",
    "hovers",
    "solve_time_median",
]
display(table[columns])

# %%
summary = table[["centroid_u", "centroid_v", "area", "angle"]].agg(["mean", "std"])
print("mean |error| over each run's second half [px, px, -, deg]")
display(summary)

# %% [markdown]
# A seed reproduces a run exactly: running seed 0 again gives the same row,
# bit for bit, except the fields that measure the machine (wall and solve
# times, memory).

# %%
again = dataclasses.asdict(RunSession(sessions[0]))
first = dataclasses.asdict(rows[0])
same = [name for name in first if name not in NON_REPRODUCIBLE_FIELDS]
assert all(row.status == "ok" for row in rows), table["error"].tolist()
assert np.all(table["valid_fraction"] > 0.9) and np.all(table["hovers"] == 0)
assert np.all(table["centroid_u"] < 60) and np.all(table["centroid_v"] < 60)
assert table["centroid_u"].nunique() == len(rows)  # the seeds differ
# (pandas' equals counts NaN, a metric that does not apply, as equal)
assert pd.Series(first)[same].equals(pd.Series(again)[same])
