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
# # 1. The image-feature model
#
# Read this next to the paper's section *Extraction of features dynamics*.
# The NMPC does not steer the camera's pixels: it steers four numbers
# computed from the polygon the camera sees,
#
# $$\tilde x = [\bar x,\ \bar y,\ \log\sigma,\ \tan a],$$
#
# the mean of the $N$ vertices, the logarithm of the area (shoelace formula)
# and the tangent of the angle from the vertex mean to the midpoint of two
# *reference vertices* (the first two). The paper derives how $\tilde x$
# moves when the camera moves with the twist
# $\nu = [v_x, v_y, v_z, \omega_x, \omega_y, \omega_z]$ (in the camera frame
# C: x right, y down, z along the optical axis):
# $\dot{\tilde x} = g(\tilde x; s)\,\nu$.
#
# This tutorial
#
# 1. computes $\tilde x$ for a small polygon and checks it by hand;
# 2. checks the point interaction matrix against a camera that really moves;
# 3. derives $g$ by machine with `pydrake.symbolic` and compares it with the
#    closed form in `model/polygon.py`, including the paper's row 3, which is
#    printed wrong;
# 4. shows why a polygon that the image window cuts (the coastline's sea)
#    does not move as the paper's $g$ says, and what `model/clipped_region.py`
#    does instead.
#
# Every section ends with `assert`s: if the code stopped computing what the
# prose says, the notebook would fail.

# %%
import matplotlib.pyplot as plt
import numpy as np
from pydrake.symbolic import Expression, Jacobian, Variable

from analysis.symbolic_g import exactly_equal
from model.clipped_region import (
    VertexKind,
    clipped_feature_interaction_matrix,
    clipped_vertex_velocities,
    vertex_motion_map,
)
from model.interaction import point_interaction_matrix, stacked_interaction_matrix
from model.polygon import (
    angle_terms,
    area_centroid,
    feature_interaction_matrix,
    paper_feature_interaction_matrix,
    polygon_state,
    signed_area,
)

np.set_printoptions(precision=4, suppress=True)

# %% [markdown]
# ## 1. The polygon state
#
# Vertices are in *normalized* image coordinates, $x = (u - c_u)/a_x$,
# $y = (v - c_v)/a_y$ (the paper's eq. (1)): the pixel column and row, shifted
# to the principal point and divided by the focal length. An `(N, 2)` array
# holds them; its first two rows are the reference vertices.

# %%
s = np.array([[0.35, -0.05], [0.30, 0.20], [0.20, 0.26], [-0.35, 0.10], [0.02, -0.20]])
x_tilde = polygon_state(s)
print("x~ = [xbar, ybar, log(area), tan(a)] =", x_tilde)

# The same numbers by hand, from the paper's definitions.
mean = s.mean(axis=0)
x, y = s[:, 0], s[:, 1]
shoelace = 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)
E1 = s[0, 0] + s[1, 0] - 2 * mean[0]
E2 = s[0, 1] + s[1, 1] - 2 * mean[1]
by_hand = np.array([mean[0], mean[1], np.log(abs(shoelace)), E2 / E1])
print("by hand                            =", by_hand)

# %% [markdown]
# Two centroids appear in the model, and they are not the same point: the
# state uses the *vertex mean* $(\bar x, \bar y)$, while the area's dynamics
# (section 3) involve the *area centroid* $(x_c, y_c)$. The angle $a$ is
# measured from the vertex mean to the midpoint of vertices 1 and 2.

# %%
centroid = area_centroid(s)
midpoint = 0.5 * (s[0] + s[1])
fig, ax = plt.subplots(figsize=(5, 4))
closed = np.vstack([s, s[:1]])
ax.plot(closed[:, 0], closed[:, 1], "k-")
ax.plot(*s[:2].T, "mo", label="reference vertices 1, 2")
ax.plot(*mean, "bx", ms=10, label="vertex mean")
ax.plot(*centroid, "r+", ms=12, label="area centroid")
ax.plot([mean[0], midpoint[0]], [mean[1], midpoint[1]], "m--", label="angle a")
ax.set_xlabel("x [normalized]")
ax.set_ylabel("y [normalized]")
ax.invert_yaxis()  # image rows grow downwards
ax.set_aspect("equal")
ax.legend(loc="upper left", fontsize=8)
ax.set_title("The polygon state's geometry")
plt.show()

# %% [markdown]
# What the state is invariant to, which tells what each component measures:
# a translation moves only the centroid; a scaling about the origin by $k$
# adds $2\log k$ to the log-area and changes neither the angle nor the
# centroid's direction. And the reference vertices matter: the same polygon
# listed from another vertex has another angle feature, which is why the
# extractor must keep a consistent vertex order from frame to frame.

# %%
np.testing.assert_allclose(x_tilde, by_hand, rtol=1e-12)
shift = np.array([0.1, -0.05])
moved = polygon_state(s + shift)
np.testing.assert_allclose(moved[:2], x_tilde[:2] + shift, rtol=1e-12)
np.testing.assert_allclose(moved[2:], x_tilde[2:], rtol=1e-12)
k = 1.5
scaled = polygon_state(k * s)
np.testing.assert_allclose(scaled[2], x_tilde[2] + 2 * np.log(k), rtol=1e-12)
np.testing.assert_allclose(scaled[3], x_tilde[3], rtol=1e-12)
assert np.linalg.norm(centroid - mean) > 0.03, "the two centroids differ"
reordered = polygon_state(np.roll(s, 1, axis=0))
assert abs(reordered[3] - x_tilde[3]) > 0.1, "the angle depends on the order"

# %% [markdown]
# ## 2. One point: the interaction matrix
#
# A point on the ground at depth $Z$ projects to $(x, y) = (X/Z, Y/Z)$. When
# the camera moves with $\nu$, the point's coordinates in C change by
# $\dot P = -v - \omega \times P$, and the projection by the interaction
# matrix $L$ (Chaumette and Hutchinson 2006):
#
# $$\dot x = -\frac{v_x}{Z} + \frac{x v_z}{Z} + x y\,\omega_x
#   - (1 + x^2)\,\omega_y + y\,\omega_z,$$
# $$\dot y = -\frac{v_y}{Z} + \frac{y v_z}{Z} + (1 + y^2)\,\omega_x
#   - x y\,\omega_y - x\,\omega_z.$$
#
# Rather than trust the formula, move a camera a tiny step and compare.


# %%
def project(P):
    """Normalized image coordinates of points ``(..., 3)`` in C."""
    return P[..., :2] / P[..., 2:3]


def move_points(P, nu, dt):
    """The points ``(..., 3)`` in C after the camera moved ``dt`` with ``nu``."""
    v, w = nu[:3], nu[3:]
    return P - (v + np.cross(w, P)) * dt


Z = 8.0
point = np.array([0.3, -0.2])
P = Z * np.array([point[0], point[1], 1.0])
nu = np.array([0.4, -0.3, 0.5, 0.1, -0.2, 0.3])
dt = 1e-6
measured = (project(move_points(P, nu, dt)) - point) / dt
predicted = point_interaction_matrix(point[0], point[1], Z) @ nu
print("finite difference:", measured, " L nu:", predicted)

# %%
np.testing.assert_allclose(measured, predicted, rtol=1e-4)

# %% [markdown]
# ## 3. The polygon: g derived by machine
#
# By the chain rule, $\dot{\tilde x} = \frac{\partial \tilde x}{\partial s}
# \dot s = \frac{\partial \tilde x}{\partial s} L(s)\,\nu$, with $L$ the
# stacked point matrices. The paper works this out by hand (eq.
# (full_dynamics_matrix)). Here `pydrake.symbolic` does it: the vertices and
# the depth become symbolic `Variable`s, the model's own functions
# (`signed_area`, `angle_terms`, `stacked_interaction_matrix`) build
# `Expression`s from them, and `Jacobian` differentiates.
#
# The area enters as $\log A$ of the *signed* area $A$ (vertices turning from
# +x towards +y, as `s` above does): $d\log|A| = dA/A$ for either
# orientation, so the result holds for both.

# %%
N = 4
vertex_variables = np.array(
    [[Variable(f"x{j + 1}"), Variable(f"y{j + 1}")] for j in range(N)]
)
depth = Variable("Z")
s_symbolic = np.vectorize(Expression, otypes=[object])(vertex_variables)
E1_symbolic, E2_symbolic = angle_terms(s_symbolic)
A_symbolic = signed_area(s_symbolic)
x_tilde_symbolic = np.array(
    [
        s_symbolic[:, 0].sum() / N,
        s_symbolic[:, 1].sum() / N,
        np.log(A_symbolic),
        E2_symbolic / E1_symbolic,
    ]
)
gradient = Jacobian(x_tilde_symbolic, vertex_variables.reshape(-1))
g_derived = gradient @ stacked_interaction_matrix(s_symbolic, Expression(depth))
print("derived g_11 =", g_derived[0, 0].Expand())
print(f"derived g_34 = {str(g_derived[2, 3])[:160]}...")
print(f"  ({len(str(g_derived[2, 3]))} characters: the paper's 'some work')")

# %% [markdown]
# The model's closed form is scalar-generic, so it too accepts the symbolic
# vertices. `analysis.symbolic_g.exactly_equal` turns two expressions into
# rational functions and checks that the numerator of their difference
# vanishes coefficient by coefficient: an exact comparison, not a numerical
# one.

# %%
g_model = feature_interaction_matrix(s_symbolic, Expression(depth))
g_printed = paper_feature_interaction_matrix(s_symbolic, Expression(depth))
agrees_model = np.array(
    [
        [exactly_equal(g_derived[i, j], g_model[i, j]) for j in range(6)]
        for i in range(4)
    ]
)
agrees_printed = np.array(
    [
        [exactly_equal(g_derived[i, j], g_printed[i, j]) for j in range(6)]
        for i in range(4)
    ]
)
print("derived == model's closed form:\n", agrees_model)
print("derived == the paper's printed matrix:\n", agrees_printed)

# %% [markdown]
# Every entry of the closed form is right. The printed matrix is right
# except for two entries, $g_{34}$ and $g_{35}$ of row 3 (the log-area row).
# The paper prints
#
# $$g_3 = \Big[0,\ 0,\ \tfrac{2}{Z},\ 9\sum_j (y_j + y_{j+1}) d_j,\
#   -9\sum_j (x_j + x_{j+1}) d_j,\ 0\Big],\qquad
#   d_j = x_j y_{j+1} - x_{j+1} y_j,$$
#
# while the derivative of $\log A$ is
#
# $$g_3 = [0,\ 0,\ 2/Z,\ 3 y_c,\ -3 x_c,\ 0],\qquad
#   x_c = \frac{1}{6A}\sum_j (x_j + x_{j+1}) d_j,$$
#
# with $(x_c, y_c)$ the area centroid. The two differ by the factor $18A$,
# which the symbolic check below confirms exactly.

# %%
print("model   g_34 =", g_model[2, 3])
print("printed g_34 =", g_printed[2, 3])
ratio_is_18A = [
    exactly_equal(g_printed[2, j], 18 * A_symbolic * g_model[2, j]) for j in (3, 4)
]
print("printed = 18 A x exact, for g_34 and g_35:", ratio_is_18A)

# %%
assert agrees_model.all()
assert sorted(map(tuple, np.argwhere(~agrees_printed))) == [(2, 3), (2, 4)]
assert all(ratio_is_18A)

# %% [markdown]
# Numerically, on random polygons: the ratio of the printed entries to the
# exact ones is $18A$, so the printed row is wrong by a factor that depends
# on the polygon's size (and is near 1 only by accident). A finite
# difference of $\log A$ under a small roll rate $\omega_x$ sides with the
# exact row.

# %%
rng = np.random.default_rng(0)
areas, ratios = [], []
for _ in range(12):
    angles = np.sort(rng.uniform(0, 2 * np.pi, 5))
    radius = rng.uniform(0.1, 0.6)
    polygon = radius * np.stack([np.cos(angles), np.sin(angles)], 1)
    polygon = polygon + rng.uniform(-0.3, 0.3, 2)
    exact = feature_interaction_matrix(polygon, Z)
    printed = paper_feature_interaction_matrix(polygon, Z)
    areas.append(signed_area(polygon))
    ratios.append(printed[2, 3] / exact[2, 3])
areas, ratios = np.array(areas), np.array(ratios)

fig, ax = plt.subplots(figsize=(4.5, 3.5))
ax.plot(18 * areas, ratios, "o")
ax.plot([0, 18 * areas.max()], [0, 18 * areas.max()], "k--", lw=0.8, label="y = x")
ax.set_xlabel("18 A")
ax.set_ylabel("printed g_34 / exact g_34")
ax.legend()
ax.set_title("The printed row 3 is off by 18 A")
plt.show()

roll = np.array([0.0, 0.0, 0.0, 0.2, 0.0, 0.0])
P_vertices = Z * np.column_stack([s, np.ones(len(s))])
s_later = project(move_points(P_vertices, roll, dt))
log_area_rate = (np.log(signed_area(s_later)) - np.log(signed_area(s))) / dt
print(
    "d log(area)/dt: finite difference",
    log_area_rate,
    " exact row",
    feature_interaction_matrix(s, Z)[2] @ roll,
    " printed row",
    paper_feature_interaction_matrix(s, Z)[2] @ roll,
)

# %%
np.testing.assert_allclose(ratios, 18 * areas, rtol=1e-9)
np.testing.assert_allclose(
    log_area_rate, feature_interaction_matrix(s, Z)[2] @ roll, rtol=1e-4
)
assert abs(
    paper_feature_interaction_matrix(s, Z)[2] @ roll - log_area_rate
) > 0.1 * abs(log_area_rate)

# %% [markdown]
# ## 4. A polygon the window cuts
#
# The paper's $g$ assumes that every vertex is a physical point. For the
# coastline that is false: the sea fills one side of the image, and its
# polygon is the part of the sea inside a fixed window (the extractor's
# *level window*). Such a polygon has vertices of several kinds
# (`model.clipped_region.VertexKind`):
#
# - `EDGE_X`: where the shore crosses a horizontal window edge; it slides
#   along the edge (its row is fixed), following the shore;
# - `ARC_ROW`: a sample of the shore at a fixed row between two crossings;
#   it moves as a crossing of that row;
# - `CORNER`: a window corner inside the sea; it does not move at all;
# - `MATERIAL`: a real point of the contour (every vertex of a target fully
#   in view).
#
# All of it is linear in the material point velocities $w = L(s)\nu$: the
# vertices move by $K w$, with the *vertex motion map* $K$ built from the
# kinds and the shore's tangents (`vertex_motion_map`).
#
# A small example: the sea is left of the straight shore
# $x = 0.2 + 0.3\,y$, the window is $[-1, 1] \times [-0.6, 0.6]$.

# %%
window_x, window_y = (-1.0, 1.0), (-0.6, 0.6)


def shore_x(row, shore):
    """The shore's ``x`` at image row ``row``, the shore a dense polyline."""
    order = np.argsort(shore[:, 1])
    return np.interp(row, shore[order, 1], shore[order, 0])


def sea_polygon(shore):
    """The window-cut sea: top crossing, mid-row sample, bottom crossing,
    and the two left corners (positive signed area)."""
    rows = [window_y[0], 0.5 * (window_y[0] + window_y[1]), window_y[1]]
    on_shore = [[shore_x(row, shore), row] for row in rows]
    corners = [[window_x[0], window_y[1]], [window_x[0], window_y[0]]]
    return np.array(on_shore + corners)


shore_rows = np.linspace(-1.5, 1.5, 301)
shore = np.column_stack([0.2 + 0.3 * shore_rows, shore_rows])
sea = sea_polygon(shore)
kinds = [
    VertexKind.EDGE_X,
    VertexKind.ARC_ROW,
    VertexKind.EDGE_X,
    VertexKind.CORNER,
    VertexKind.CORNER,
]
tangent = np.array([0.3, 1.0]) / np.hypot(0.3, 1.0)
tangents = np.array([tangent, tangent, tangent, [0, 0], [0, 0]])
K = vertex_motion_map(kinds, tangents)
print("sea polygon:\n", sea, "\nsigned area:", signed_area(sea))

# %% [markdown]
# Now move the camera a tiny step: move the shore's *material* points (they
# are on the ground, at depth $Z$), cut the moved sea by the same window
# again, and compare the vertices' velocities with $K L \nu$ (the clipped
# model) and with $L \nu$ (the paper's, every vertex a material point).

# %%
nu = np.array([0.5, 0.3, 0.2, 0.0, 0.0, 0.15])
P_shore = Z * np.column_stack([shore, np.ones(len(shore))])
sea_later = sea_polygon(project(move_points(P_shore, nu, dt)))
true_velocity = (sea_later - sea) / dt
clipped_velocity = clipped_vertex_velocities(sea, Z, nu, K)
point_velocity = (stacked_interaction_matrix(sea, Z) @ nu).reshape(sea.shape)
for name, velocity in (
    ("re-cut polygon", true_velocity),
    ("clipped model K L nu", clipped_velocity),
    ("paper's model L nu", point_velocity),
):
    print(f"{name:22s}", velocity.reshape(-1).round(4))

fig, ax = plt.subplots(figsize=(6, 4))
ax.add_patch(plt.Rectangle((-1, -0.6), 2, 1.2, fill=False, ls=":", label="window"))
ax.fill(*sea.T, color="tab:blue", alpha=0.3, label="sea polygon")
# One scale for all arrows (2 normalized units per 1/s), so they compare.
for velocity, colour, width, label in (
    (true_velocity, "k", 0.012, "re-cut (under K L nu)"),
    (clipped_velocity, "tab:green", 0.005, "K L nu"),
    (point_velocity, "tab:red", 0.005, "L nu"),
):
    ax.quiver(
        *sea.T,
        *velocity.T,
        color=colour,
        angles="xy",
        scale_units="xy",
        scale=0.5,
        width=width,
        label=label,
    )
ax.set_xlim(-1.3, 1.3)
ax.invert_yaxis()
ax.set_aspect("equal")
ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.02, 0.5))
ax.set_title("Vertex velocities of a window-cut region")
plt.show()

# %% [markdown]
# The corners stay where they are, and the crossings slide along their
# edges; the clipped model says so, the point model does not. The features
# inherit the error: with $K$, $g$ becomes
# $\frac{\partial\tilde x}{\partial s} K L$
# (`clipped_feature_interaction_matrix`), which matches the re-cut polygon's
# feature rates; the paper's $g$ does not (under a sideways motion
# $v_x$ the vertex mean moves by far less than the point model's $-v_x/Z$).

# %%
feature_rate = (polygon_state(sea_later) - polygon_state(sea)) / dt
print("x~ rate, re-cut      ", feature_rate)
print("x~ rate, clipped g nu", clipped_feature_interaction_matrix(sea, Z, K) @ nu)
print("x~ rate, paper's g nu", feature_interaction_matrix(sea, Z) @ nu)
sideways = np.array([1.0, 0, 0, 0, 0, 0])
mean_x_gain = clipped_feature_interaction_matrix(sea, Z, K)[0] @ sideways
print(
    f"mean-x per unit of -vx/Z: {mean_x_gain / (-1 / Z):.2f} (point model: 1)",
)

# %%
np.testing.assert_allclose(true_velocity, clipped_velocity, atol=1e-4)
np.testing.assert_allclose(true_velocity[3:], 0.0, atol=1e-9)  # corners
np.testing.assert_allclose(true_velocity[[0, 2], 1], 0.0, atol=1e-9)  # on edges
assert np.abs(point_velocity - true_velocity).max() > 0.03
np.testing.assert_allclose(
    feature_rate, clipped_feature_interaction_matrix(sea, Z, K) @ nu, atol=1e-4
)
assert np.abs(feature_interaction_matrix(sea, Z) @ nu - feature_rate).max() > 0.01
assert 0.2 < mean_x_gain / (-1 / Z) < 0.8
