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
# # 3. The NMPC and its barriers
#
# Read this next to the paper's sections *Control Development* and
# *Constraint embedding via barrier functions*. The NMPC solves, every
# control period, the optimal control problem (eq. (initial_ocp))
#
# $$\min_{\nu_0..\nu_{n-1}} \sum_{i=0}^{n-1} F(\tilde x_i, \nu_i)
#   + e_n^T P e_n,\qquad
#   F = e^T Q e + \nu^T R \nu + B_{\tilde x}(\tilde x) + B_\nu(\nu),$$
#
# with $e = \tilde x - \tilde x_{des}$ and the predictions $\tilde x_i$ of the
# coupled Euler model of tutorial 1 (eq. (discrete_time_system)). The
# barriers $B$ replace hard constraints: they grow without bound where the
# centroid leaves the view, the area leaves its bounds or a twist reaches
# its limit. This tutorial
#
# 1. plots the constraint functions $L_1$, $L_2$, their barriers and the
#    recentred barriers (`model/barriers.py`);
# 2. maps the cost $J_n$ as the first twist varies
#    (`control.mpc.VisualServoMpc.cost_and_gradient`);
# 3. takes one solve apart: the plan, the predicted states, the barriers
#    along them, the solver's statistics, and IPOPT as the reference;
# 4. shows what the weights $R$ and $Q$ do in closed loop.

# %%
import dataclasses

import matplotlib.pyplot as plt
import numpy as np

from control.config import MpcConfig
from control.mpc import VisualServoMpc
from model.barriers import (
    StateBarrierParams,
    bump_and_derivative,
    constraint_L1_and_gradient,
    constraint_L2_and_gradient,
    input_barrier_and_gradient,
    state_barrier_and_gradient,
)
from model.camera import CameraIntrinsics
from model.polygon import polygon_state
from model.prediction import euler_step

np.set_printoptions(precision=4, suppress=True)

# %% [markdown]
# ## 1. Constraint functions and barriers
#
# Both constraints share one shape. With $\rho = d/\gamma$ the distance to
# the constraint's boundary in units of its margin,
#
# $$L(\rho) = \begin{cases} 0 & \rho \le 0 \\
#   1 - \exp\!\big(-(\tfrac{\rho}{\rho - 1})^2\big) & 0 < \rho < 1 \\
#   1 & \rho \ge 1 \end{cases}$$
#
# which is smooth at $\rho = 1$: all its derivatives vanish there. $L_1$
# measures the centroid's distance to the nearest edge of the field of view
# (margins $\gamma_x$, $\gamma_y$), $L_2$ the area's distance to the nearer of
# its bounds (margin $\delta$). The barrier is $b = 1/L$.

# %%
intrinsics = CameraIntrinsics()
params = StateBarrierParams(fov_bounds=intrinsics.field_of_view())
print(params)

rho = np.linspace(-0.2, 1.4, 801)
L, dL = bump_and_derivative(rho)
xs = np.linspace(-1.5, 1.5, 301)
ys = np.linspace(-1.0, 1.0, 201)
X, Y = np.meshgrid(xs, ys)
L1, _ = constraint_L1_and_gradient(np.column_stack([X.ravel(), Y.ravel()]), params)
sigma = np.linspace(0.01, 4.2, 600)
L2, _ = constraint_L2_and_gradient(np.log(sigma), params)

fig, axes = plt.subplots(1, 3, figsize=(14, 3.6))
axes[0].plot(rho, L, label="L(rho)")
axes[0].plot(rho, dL, label="dL/drho")
axes[0].set(xlabel="rho = d / margin", title="the shape of L1 and L2")
axes[0].legend()
image = axes[1].contourf(X, Y, L1.reshape(X.shape), levels=20)
fig.colorbar(image, ax=axes[1])
axes[1].set(xlabel="xbar", ylabel="ybar", title="L1 over the image")
axes[1].invert_yaxis()
axes[2].plot(sigma, L2, label="L2")
with np.errstate(divide="ignore"):
    axes[2].plot(sigma, np.minimum(1.0 / L2, 5.0), label="b2 = 1/L2 (clipped at 5)")
axes[2].set(xlabel="area sigma [normalized^2]", title="L2 and its barrier")
axes[2].legend()
plt.tight_layout()
plt.show()

# %%
assert np.all(L[rho <= 0] == 0) and np.all(L[rho >= 1] == 1)
inside = (rho > 0) & (rho < 1)
assert np.all(np.diff(L[inside]) >= 0)  # non-decreasing across the margin
assert 0 < L[np.searchsorted(rho, 0.5)] < 1
assert abs(dL[np.searchsorted(rho, 0.95)]) < 1e-3  # flat as it meets 1
assert L1.reshape(X.shape)[100, 150] == 1.0  # image centre: far from edges
assert np.all(L1.reshape(X.shape)[:, np.abs(xs) >= 1.4281] == 0.0)  # out of view
assert np.all(L2[(sigma < 0.05) | (sigma > 4.0)] == 0.0)

# %% [markdown]
# The barrier alone is not zero at the goal, so the paper *recentres* it
# (Wills and Heath 2004):
# $r(\tilde x) = b(\tilde x) - b(\tilde x_{des}) - \nabla b(\tilde x_{des})^T
# (\tilde x - \tilde x_{des})$, zero with zero gradient at $\tilde x_{des}$,
# and $B_{\tilde x} = r_1 + r_2$. Where $\tilde x_{des}$ lies on the plateau
# ($L = 1$, far from every boundary), the recentred barrier is zero on the
# whole plateau and grows only within the margins. The input barrier
# $B_\nu = \sum_p \big(-\tfrac{2}{m_p} + \tfrac{1}{m_p - \nu_p}
# + \tfrac{1}{m_p + \nu_p}\big)$ is zero at $\nu = 0$ and unbounded at the
# limits $\pm m_p$.
#
# The goal of this tutorial: a rectangle in the middle of the image, its
# reference vertices on its right side, so that $\tan a_{des} = 0$.

# %%
desired = np.array([[0.3, -0.2], [0.3, 0.2], [-0.3, 0.2], [-0.3, -0.2]])
x_desired = polygon_state(desired)
print("x~_des =", x_desired)

line = np.tile(x_desired, (len(xs), 1))
line[:, 0] = xs  # move the centroid across the image
B, dB = state_barrier_and_gradient(line, x_desired, params)
nu_max = np.asarray(MpcConfig().nu_max)
vx = np.linspace(-1.2, 1.2, 481)
twists = np.zeros((len(vx), 6))
twists[:, 0] = vx
B_nu, _ = input_barrier_and_gradient(twists, nu_max)

fig, axes = plt.subplots(1, 2, figsize=(11, 3.4))
axes[0].plot(xs, np.minimum(B, 20.0))
axes[0].set(xlabel="xbar (others at x~_des)", ylabel="B_x (clipped at 20)", title="B_x")
axes[1].plot(vx, np.minimum(B_nu, 20.0))
axes[1].set(xlabel="vx [m/s] (others 0)", ylabel="B_nu (clipped at 20)", title="B_nu")
plt.tight_layout()
plt.show()

# %%
at_goal = np.argmin(np.abs(xs - x_desired[0]))
assert B[at_goal] == 0.0 and np.allclose(dB[at_goal], 0.0)
assert np.all(B[np.isfinite(B)] >= 0.0)
plateau = np.abs(xs) < 1.4281 - params.gamma[0]
assert np.allclose(B[plateau], 0.0)
assert np.all(np.isinf(B[np.abs(xs) >= 1.4281]))
assert B_nu[np.argmin(np.abs(vx))] == 0.0
assert np.all(np.isinf(B_nu[np.abs(vx) >= nu_max[0]]))
assert np.all(B_nu[(np.abs(vx) > 0.01) & (np.abs(vx) < nu_max[0])] > 0)

# %% [markdown]
# ## 2. The cost landscape
#
# `VisualServoMpc` is the pure controller (no Drake system around it): a
# `MpcConfig` (horizon $n = 10$, step 0.05 s, the authors' weights, four
# free twist components $v_x, v_y, v_z, \omega_z$ as a multirotor has), and
# `cost_and_gradient(plan, vertices, depth, x_desired)` evaluates $J_n$ and
# its gradient for a plan of shape `(n, 4)`.
#
# The camera sees the goal rectangle shifted right and up, shrunk and
# rotated. Holding every twist of the plan at zero but the first, the cost
# over the first twist's $(v_x, v_y)$ is a bowl, cut off where the input
# barrier reaches its limit (the square $|v| < 1$ m/s).

# %%
config = MpcConfig(solver="rti")
mpc = VisualServoMpc(config, field_of_view=intrinsics.field_of_view())
c, s = np.cos(0.15), np.sin(0.15)
vertices = desired @ np.array([[c, s], [-s, c]]) * 0.9 + [0.15, -0.1]
depth = 10.0
x_now = polygon_state(vertices)
print("x~ now =", x_now, "\nerror  =", x_now - x_desired)

zero_plan = np.zeros((config.horizon, config.dof))
J_zero, gradient = mpc.cost_and_gradient(zero_plan, vertices, depth, x_desired)
speeds = np.linspace(-0.98, 0.98, 33)
J = np.empty((len(speeds), len(speeds)))
for i, a in enumerate(speeds):
    for j, b in enumerate(speeds):
        plan = zero_plan.copy()
        plan[0, :2] = a, b
        J[j, i] = mpc.cost_and_gradient(plan, vertices, depth, x_desired)[0]
best = np.unravel_index(np.argmin(J), J.shape)
best_vx, best_vy = speeds[best[1]], speeds[best[0]]

fig, ax = plt.subplots(figsize=(5.5, 4.5))
image = ax.contourf(speeds, speeds, np.log10(J), levels=30)
fig.colorbar(image, ax=ax, label="log10 J")
ax.plot(best_vx, best_vy, "r*", ms=12, label="lowest on the grid")
ax.set(xlabel="first vx [m/s]", ylabel="first vy [m/s]", title="J over the first twist")
ax.legend()
plt.show()

# %% [markdown]
# The bowl's bottom is where the point interaction matrix says it should
# be: the centroid is right of the goal ($e_1 > 0$), and $\dot{\bar x} =
# -v_x/Z$, so the camera must move right ($v_x > 0$); it is above the goal
# ($e_2 < 0$), so $v_y < 0$. The gradient that the solvers use (an adjoint
# recursion through the Euler model) matches a finite difference.

# %%
print(f"lowest cost on the grid at vx = {best_vx:.2f}, vy = {best_vy:.2f} m/s")
assert best_vx > 0.1 and best_vy < -0.05
assert J_zero > J.min()
rng = np.random.default_rng(0)
plan = rng.uniform(-0.3, 0.3, zero_plan.shape)
J_plan, gradient = mpc.cost_and_gradient(plan, vertices, depth, x_desired)
direction = rng.normal(size=plan.shape)
h = 1e-6
J_plus = mpc.cost_and_gradient(plan + h * direction, vertices, depth, x_desired)[0]
J_minus = mpc.cost_and_gradient(plan - h * direction, vertices, depth, x_desired)[0]
np.testing.assert_allclose(
    (J_plus - J_minus) / (2 * h), np.sum(gradient * direction), rtol=1e-5
)

# %% [markdown]
# ## 3. One solve, taken apart
#
# `solve` is one control step: it checks the state against the barriers,
# warm starts, runs the solver and checks its answer, and returns the first
# twist (all six components, $\omega_x = \omega_y = 0$ here) with an
# `MpcStats`: the status, the plan, the predicted states along it, the
# constraint values now, the iterations and the time taken. The closed
# loops use the real-time iteration (`solver="rti"`): two Gauss-Newton
# steps a control period, converging over the periods through the warm
# start. IPOPT solves the same OCP to convergence and is the reference.

# %%
nu, stats = mpc.solve(vertices, depth, x_desired)
L1_along, _ = constraint_L1_and_gradient(stats.predicted_states[:, :2], params)
L2_along, _ = constraint_L2_and_gradient(stats.predicted_states[:, 2], params)
print("first twist nu =", nu)
print(
    f"status {stats.status}, {stats.iterations} iterations, "
    f"{1e3 * stats.solve_time:.1f} ms, J = {stats.cost:.1f} (zero plan: {J_zero:.1f})"
)
converged = {}
for label, solver_config in (
    ("rti, 20 iterations", dataclasses.replace(config, rti_iterations=20)),
    ("ipopt", dataclasses.replace(config, solver="ipopt", max_solve_time=10.0)),
):
    reference = VisualServoMpc(solver_config, field_of_view=intrinsics.field_of_view())
    converged[label] = reference.solve(vertices, depth, x_desired)
    print(f"{label}: nu = {converged[label][0]}, J = {converged[label][1].cost:.2f}")

steps = np.arange(config.horizon + 1)
fig, axes = plt.subplots(1, 3, figsize=(14, 3.4))
for k, label in enumerate(["xbar", "ybar", "log(area)", "tan(a)"]):
    axes[0].plot(steps, stats.predicted_states[:, k] - x_desired[k], label=label)
axes[0].set(xlabel="prediction step i", title="predicted x~_i - x~_des")
axes[0].legend()
for k, label in zip((0, 1, 2, 5), ("vx", "vy", "vz", "wz"), strict=True):
    axes[1].step(steps[:-1], stats.plan[:, k], where="post", label=label)
axes[1].set(xlabel="prediction step i", title="the plan [m/s, rad/s]")
axes[1].legend()
axes[2].plot(steps, L1_along, "o-", label="L1")
axes[2].plot(steps, L2_along, "s-", label="L2")
axes[2].set(xlabel="prediction step i", title="constraints along the prediction")
axes[2].set_ylim(0, 1.05)
axes[2].legend()
plt.tight_layout()
plt.show()

# %% [markdown]
# The plan moves the camera right and up and turns it, tapering off over
# the horizon; the predicted $\bar x$ and angle errors shrink. The predicted
# $\bar y$ error grows a little, and the model says why: the yaw rate moves
# an off-centre centroid, $\dot{\bar y} = -v_y/Z - \bar x\,\omega_z + \dots$,
# and with $\bar x = 0.15$ that outweighs $v_y$ for now. The predicted states
# stay on the barriers' plateau ($L_1 = L_2 = 1$). Two iterations already
# lower the cost most of the way; twenty reach IPOPT's optimum.

# %%
assert stats.status == "solved" and stats.success
np.testing.assert_array_equal(nu, stats.plan[0])
np.testing.assert_allclose(stats.predicted_states[0], x_now)
assert stats.cost < J_zero
final_error = np.abs(stats.predicted_states[-1] - x_desired)
assert np.all(final_error[[0, 3]] < np.abs(x_now - x_desired)[[0, 3]])
xbar, wz, vy = x_now[0], stats.plan[0, 5], stats.plan[0, 1]
assert -xbar * wz < vy / depth < 0  # the yaw's pull on ybar beats v_y's
assert final_error[1] > abs(x_now[1] - x_desired[1])
assert np.all(L1_along == 1.0) and np.all(L2_along == 1.0)
J_rti, J_ipopt = converged["rti, 20 iterations"][1].cost, converged["ipopt"][1].cost
np.testing.assert_allclose(J_rti, J_ipopt, rtol=1e-4)
assert J_ipopt < stats.cost

# %% [markdown]
# ## 4. What the weights do
#
# A closed loop without Drake: the "plant" is the model itself (the coupled
# Euler model in five substeps a control period), the controller is
# `VisualServoMpc.solve`, 60 steps (3 s). First the weight $R$ of the
# twists, scaled by 0.2, 1 and 5: a dearer twist is a smaller first twist
# and a slower convergence of the centroid.
#
# Then $Q_{33}$, the weight of the log-area error. The authors' value is 1
# (against $Q_{11} = Q_{22} = 650$ and $R_{v_z} = 300$): with it, the area
# error hardly moves in 3 s; the weight has to grow by four orders of
# magnitude before the camera descends ($v_z > 0$, along the optical axis)
# fast enough to restore the area. The project's scenarios choose their
# weights by a study for this reason (`examples/tune_coastline.py`).


# %%
def closed_loop(config, steps=60, substeps=5):
    """|x~ - x~_des| after each control step, and the first twist."""
    controller = VisualServoMpc(config, field_of_view=intrinsics.field_of_view())
    s, x = vertices.copy(), x_now.copy()
    errors, first = [], None
    for _ in range(steps):
        nu, _ = controller.solve(s, depth, x_desired)
        first = nu if first is None else first
        for _ in range(substeps):
            s, x = euler_step(s, x, nu, depth, config.dt / substeps)
        errors.append(np.abs(polygon_state(s) - x_desired))
    return np.array(errors), first


time = config.dt * np.arange(1, 61)
fig, axes = plt.subplots(1, 2, figsize=(12, 3.6))
R_sweep = {}
for scale in (0.2, 1.0, 5.0):
    R = [scale * r for r in config.R]
    R_sweep[scale] = closed_loop(dataclasses.replace(config, R=R))
    axes[0].plot(time, R_sweep[scale][0][:, 0], label=f"R x {scale}")
axes[0].set(xlabel="t [s]", ylabel="|xbar - xbar_des|", title="scaling R")
axes[0].legend()
Q33_sweep = {}
for q33 in (1.0, 100.0, 10000.0):
    Q = list(config.Q)
    Q[2] = q33
    Q33_sweep[q33] = closed_loop(dataclasses.replace(config, Q=Q, P=Q))
    axes[1].plot(time, Q33_sweep[q33][0][:, 2], label=f"Q_33 = {q33:g}")
axes[1].set(xlabel="t [s]", ylabel="|log(area) error|", title="the log-area weight")
axes[1].legend()
plt.tight_layout()
plt.show()
for scale, (errors, first) in R_sweep.items():
    print(
        f"R x {scale}: first twist {first[[0, 1, 2, 5]]},",
        f"|xbar error| at 3 s {errors[-1, 0]:.4f}",
    )

# %%
first_speed = [np.linalg.norm(R_sweep[scale][1][:2]) for scale in (0.2, 1.0, 5.0)]
final_centroid = [R_sweep[scale][0][-1, 0] for scale in (0.2, 1.0, 5.0)]
assert first_speed[0] > first_speed[1] > first_speed[2]
assert final_centroid[0] < final_centroid[1] < final_centroid[2]
area_error = {q33: Q33_sweep[q33][0][-1, 2] for q33 in Q33_sweep}
initial_area_error = abs(x_now[2] - x_desired[2])
assert area_error[1.0] > 0.9 * initial_area_error  # hardly moves
assert area_error[10000.0] < 0.5 * initial_area_error
assert area_error[1.0] > area_error[100.0] > area_error[10000.0]
