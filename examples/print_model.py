"""Prints the paper's image-feature model for a sample polygon.

For a polygon seen by the authors' camera (720 x 480 px, focal 252.07 px)
at a given depth, prints the vertices, the polygon state
x~ = [xbar, ybar, log(area), tan(a)], the exact feature interaction matrix
g(x~; s), the paper's printed one (row 3 differs), and the barrier values.

Example:
    python examples/print_model.py --depth 12 --vertices 8
"""

from __future__ import annotations

import argparse

import numpy as np

from model.barriers import StateBarrierParams, state_barrier_and_gradient
from model.camera import CameraIntrinsics
from model.polygon import (
    area_centroid,
    feature_interaction_matrix,
    paper_feature_interaction_matrix,
    polygon_state,
    signed_area,
)


def sample_polygon(count: int, seed: int) -> np.ndarray:
    """A star-shaped polygon of ``count`` vertices in normalized coordinates."""
    rng = np.random.default_rng(seed)
    angles = np.linspace(-0.3, 2 * np.pi - 0.3, count, endpoint=False)
    radii = 0.35 * rng.uniform(0.7, 1.0, count)
    return np.stack(
        [0.1 + radii * np.cos(angles), -0.05 + 0.8 * radii * np.sin(angles)], 1
    )


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--depth", type=float, default=10.0, help="depth Z [m] (default: %(default)s)"
    )
    parser.add_argument(
        "--vertices", type=int, default=6, help="vertex count N (default: %(default)s)"
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="polygon seed (default: %(default)s)"
    )
    args = parser.parse_args(argv)

    np.set_printoptions(precision=4, suppress=True, linewidth=100)
    intrinsics = CameraIntrinsics()
    s = sample_polygon(args.vertices, args.seed)
    state = polygon_state(s)
    exact = feature_interaction_matrix(s, args.depth)
    paper = paper_feature_interaction_matrix(s, args.depth)
    barrier, _ = state_barrier_and_gradient(
        state[None],
        np.array([0.0, 0.0, state[2], state[3]]),
        StateBarrierParams(fov_bounds=intrinsics.field_of_view()),
    )
    print(f"camera: {intrinsics}")
    print(f"vertices s (normalized), N = {args.vertices}:\n{s}")
    print(f"vertices (pixels):\n{intrinsics.normalized_to_pixel(s)}")
    print(f"signed area: {signed_area(s):.6f}, area centroid: {area_centroid(s)}")
    print(f"state x~ = [xbar, ybar, log(area), tan(a)]: {state}")
    print(f"exact g(x~; s) at Z = {args.depth} m:\n{exact}")
    print(f"g as printed in the paper (row 3 differs):\n{paper}")
    print(f"row 3 ratio printed/exact (wx, wy): {paper[2, 3:5] / exact[2, 3:5]}")
    print(f"state barrier B_x against a centred goal: {barrier[0]:.6f}")


if __name__ == "__main__":
    main()
