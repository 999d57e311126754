"""Benchmark: the project's NMPC (Drake) against the same OCP in CasADi.

The OCP is the paper's (eq. (initial_ocp)), identical on both sides: the
coupled Euler model with the exact g, the recentred state barrier, the
input barrier, box bounds on the twist. The CasADi side is multiple
shooting (twists, vertices and x~ at every node are variables), solved by
IPOPT with the exact Hessian, warm started from the shifted previous
solution and multipliers.

Every (controller, size) runs in its own spawned process (IPOPT is not
thread-safe; the peak RSS is then that controller's), in a closed loop of
``--steps`` steps with a kinematic camera: the true model at dt / 10, the
depth changing as Z' = -vz, the target drifting on the image as
``0.05 [sin(2 pi t / 10), cos(2 pi t / 10)]`` 1/s, known to both.

Tables:

1. for (N, n, dof) in ``--sizes``: median and p99 step time (wall: the
   project's ``MpcStats.solve_time``, its whole control step from the
   measurement to the twist; CasADi's whole ``solve``, from the same data
   to the twist: parameters, warm start, solver call and unpacking), the
   ratios project / CasADi, median iterations (IPOPT through Drake
   reports cost evaluations instead), the peak RSS, and the closed-loop
   integrated absolute error ``IAE = sum_k |e_k|_1 dt`` with its
   relative difference to CasADi. The ratios come from ``--rounds``
   further processes a mode, each running the mode's closed loop and
   CasADi's side by side, a step of one then of the other, so that a
   shared machine's slow spells fall on both alike: the median of their
   ratios of medians, with the range; once to CasADi's whole step (like
   for like) and once to its solver call alone (CasADi's median call is
   also in its row);
2. the project's median solve time against N (``--scale-vertices``) and n
   (``--scale-horizons``);
3. with ``--deadline-steps K``: missed 50 ms deadlines of the fastest mode
   over K steps at the first size.

Run: ``python bench/nmpc_vs_casadi.py`` (after ``pip install -e ".[bench]"``);
``--help`` lists the flags.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
import platform
import resource
import time

import numpy as np
from _machine import machine_line

__all__ = ["main"]

DT = 0.05  # control period and prediction step [s]
DEADLINE = 0.05  # [s]
Q = (650.0, 650.0, 1.0, 180.0)  # the authors' weights
R = {4: (5.0, 10.0, 300.0, 5.0), 6: (5.0, 10.0, 300.0, 50.0, 50.0, 5.0)}
# "rti": two Gauss-Newton iterations a step, each an unconstrained Newton
# step of the barrier-augmented cost (qp_solver "newton"); "rti_numpy": the
# same on the numpy horizon (MpcConfig.evaluation "numpy", the one the
# compiled kernels replaced); "rti1": one iteration; "rti_clarabel": two,
# each a box-constrained QP solved by Clarabel. All but "rti_numpy"
# evaluate the horizon by the compiled kernels (the default).
MODES = ("rti", "rti_numpy", "rti1", "rti_clarabel", "ipopt", "casadi")


def polygon(N, radius, center, angle):
    """A regular N-gon; vertices 0 and 1 straddle the direction ``angle``."""
    theta = (np.arange(N) - 0.5) * 2 * np.pi / N + angle
    return np.asarray(center) + radius * np.stack([np.cos(theta), np.sin(theta)], 1)


def drift(t, N):
    """Image-plane target motion at time t [1/s], the same for every vertex."""
    phase = 2 * np.pi * t / 10.0
    return np.tile(0.05 * np.array([np.sin(phase), np.cos(phase)]), (N, 1))


def mpc_config(mode, n, dof):
    from control.config import MpcConfig

    return MpcConfig(
        horizon=n,
        dt=DT,
        Q=Q,
        P=Q,
        R=R[dof],
        dof=dof,
        solver={"casadi": "ipopt", "ipopt": "ipopt"}.get(mode, "rti"),
        rti_iterations=1 if mode == "rti1" else 2,
        qp_solver="clarabel" if mode == "rti_clarabel" else "newton",
        evaluation="numpy" if mode == "rti_numpy" else "compiled",
        max_solve_time=10.0,
        max_iterations=1000,
    )


class CasadiMpc:
    """The same OCP in CasADi: multiple shooting, IPOPT, exact Hessian."""

    def __init__(self, config, N):
        import casadi as ca

        from control.config import FREE_TWIST_COMPONENTS
        from model.barriers import barrier_sum_and_gradient
        from model.camera import CameraIntrinsics

        self._barrier_sum = barrier_sum_and_gradient
        self.config = config
        self.barrier = config.barrier.params(CameraIntrinsics().field_of_view())
        n, m = config.horizon, config.dof
        free = FREE_TWIST_COMPONENTS[m]
        self._n, self._m, self._N = n, m, N
        U = ca.SX.sym("U", m, n)
        S = ca.SX.sym("S", 2 * N, n + 1)
        X = ca.SX.sym("X", 4, n + 1)
        # Parameters: s0, x0, Z, x_des, ds_dt, b_des, db_des.
        p_s0, p_x0 = ca.SX.sym("s0", 2 * N), ca.SX.sym("x0", 4)
        p_Z, p_xd = ca.SX.sym("Z"), ca.SX.sym("xd", 4)
        p_ds, p_b, p_db = ca.SX.sym("ds", 2 * N), ca.SX.sym("b"), ca.SX.sym("db", 4)

        s_sym = ca.SX.sym("s", 2 * N)
        xs, ys = s_sym[0::2], s_sym[1::2]
        cross = sum(xs[j] * ys[(j + 1) % N] - xs[(j + 1) % N] * ys[j] for j in range(N))
        c = np.full(N, -2.0 / N)
        c[:2] += 1.0
        E1 = ca.dot(ca.DM(c), xs)
        E2 = ca.dot(ca.DM(c), ys)
        state = ca.vertcat(
            ca.sum1(xs) / N, ca.sum1(ys) / N, 0.5 * ca.log((0.5 * cross) ** 2), E2 / E1
        )
        G = ca.Function("G", [s_sym], [ca.jacobian(state, s_sym)])

        def interaction(s, Z):
            rows = []
            for j in range(N):
                x, y = s[2 * j], s[2 * j + 1]
                rows.append(ca.horzcat(-1 / Z, 0, x / Z, x * y, -(1 + x * x), y))
                rows.append(ca.horzcat(0, -1 / Z, y / Z, 1 + y * y, -x * y, -x))
            return ca.vertcat(*rows)

        def bump(rho):
            r = ca.fmin(ca.fmax(rho, 1e-9), 1 - 1e-9)
            inner = 1 - ca.exp(-((r / (r - 1)) ** 2))
            return ca.if_else(rho >= 1, 1, ca.if_else(rho > 0, inner, 0))

        barrier = self.barrier
        x_min, x_max, y_min, y_max = barrier.fov_bounds
        gx, gy = barrier.gamma
        a_min, a_max = barrier.area_bounds

        def state_barrier(x):
            rho1 = ca.fmin(
                ca.fmin((x[0] - x_min) / gx, (x_max - x[0]) / gx),
                ca.fmin((x[1] - y_min) / gy, (y_max - x[1]) / gy),
            )
            sigma = ca.exp(x[2])
            rho2 = ca.fmin(sigma - a_min, a_max - sigma) / barrier.delta
            b = 1 / bump(rho1) + 1 / bump(rho2)
            return b - p_b - ca.dot(p_db, x - p_xd)

        nu_max = np.asarray(config.nu_max)[list(free)]
        selection = np.eye(6)[:, list(free)]
        Qd, Rd, Pd = (ca.DM(np.asarray(w)) for w in (config.Q, config.R, config.P))
        J = 0
        g = [S[:, 0] - p_s0, X[:, 0] - p_x0]
        for k in range(n):
            nu = ca.mtimes(ca.DM(selection), U[:, k])
            L = interaction(S[:, k], p_Z)
            s_dot = ca.mtimes(L, nu) + p_ds
            g.append(S[:, k + 1] - (S[:, k] + config.dt * s_dot))
            g.append(X[:, k + 1] - (X[:, k] + config.dt * ca.mtimes(G(S[:, k]), s_dot)))
            e = X[:, k] - p_xd
            u = U[:, k]
            J += ca.dot(Qd * e, e) + ca.dot(Rd * u, u) + state_barrier(X[:, k])
            J += ca.sum1(-2 / nu_max + 1 / (nu_max - u) + 1 / (nu_max + u))
        e = X[:, n] - p_xd
        J += ca.dot(Pd * e, e)
        w = ca.vertcat(ca.vec(U), ca.vec(S), ca.vec(X))
        p = ca.vertcat(p_s0, p_x0, p_Z, p_xd, p_ds, p_b, p_db)
        self._solver = ca.nlpsol(
            "ocp",
            "ipopt",
            {"x": w, "f": J, "g": ca.vertcat(*g), "p": p},
            {
                "print_time": False,
                "ipopt": {
                    "print_level": 0,
                    "sb": "yes",
                    "tol": config.tolerance,
                    "acceptable_tol": 1e3 * config.tolerance,
                    "max_iter": config.max_iterations,
                    "mu_strategy": "adaptive",
                    "bound_relax_factor": 0.0,
                    "warm_start_init_point": "yes",
                    "mu_init": 1e-3,
                },
            },
        )
        big = np.inf
        self._lbw = np.concatenate(
            [-np.tile(nu_max, n), np.full(2 * N * (n + 1) + 4 * (n + 1), -big)]
        )
        self._ubw = -self._lbw
        self._warm = None
        self.plan = None

    def solve(self, s, Z, x_desired, ds_dt, x0):
        """``(nu, step seconds, solver-call seconds, iterations, success)``:
        the step times the whole method (the parameters, the warm start, the
        solver call and the twist), as the project's ``solve_time`` times
        its whole control step."""
        step_start = time.perf_counter()
        n, m, N = self._n, self._m, self._N
        b, db = self._barrier_sum(x_desired, self.barrier)
        p = np.concatenate([s.reshape(-1), x0, [Z], x_desired, ds_dt.reshape(-1)])
        p = np.concatenate([p, b, db[0]])
        if self._warm is None:
            U0 = np.zeros((m, n))
            w0 = np.concatenate(
                [
                    U0.reshape(-1, order="F"),
                    np.tile(s.reshape(-1), n + 1),
                    np.tile(x0, n + 1),
                ]
            )
            kwargs = {"x0": w0}
        else:
            w, lam_x, lam_g = self._warm
            U = w[: m * n].reshape(m, n, order="F")
            S = w[m * n : m * n + 2 * N * (n + 1)].reshape(2 * N, n + 1, order="F")
            X = w[m * n + 2 * N * (n + 1) :].reshape(4, n + 1, order="F")
            shift = np.r_[1 : n + 1, n]
            U = U[:, np.r_[1:n, n - 1]]
            S, X = S[:, shift], X[:, shift]
            S[:, 0], X[:, 0] = s.reshape(-1), x0
            w0 = np.concatenate(
                [
                    U.reshape(-1, order="F"),
                    S.reshape(-1, order="F"),
                    X.reshape(-1, order="F"),
                ]
            )
            kwargs = {"x0": w0, "lam_x0": lam_x, "lam_g0": lam_g}
        start = time.perf_counter()
        solution = self._solver(
            lbx=self._lbw, ubx=self._ubw, lbg=0, ubg=0, p=p, **kwargs
        )
        elapsed = time.perf_counter() - start
        stats = self._solver.stats()
        w = np.asarray(solution["x"]).reshape(-1)
        self._warm = (w, np.asarray(solution["lam_x"]), np.asarray(solution["lam_g"]))
        U = w[: m * n].reshape(m, n, order="F").T
        from control.config import FREE_TWIST_COMPONENTS

        nu = np.zeros(6)
        nu[list(FREE_TWIST_COMPONENTS[m])] = U[0]
        step = time.perf_counter() - step_start
        return nu, step, elapsed, stats["iter_count"], bool(stats["success"])


class _Loop:
    """One closed loop of a controller with the kinematic camera."""

    def __init__(self, mode, N, n, dof):
        from control.mpc import VisualServoMpc
        from model.polygon import polygon_state

        self.mode, self.N = mode, N
        config = mpc_config(mode, n, dof)
        self.x_desired = polygon_state(polygon(N, 0.35, (0.0, 0.0), 0.0))
        self.s = polygon(N, 0.28, (0.4, -0.3), 0.3)
        self.Z = 2.0
        self.controller = (
            CasadiMpc(config, N) if mode == "casadi" else VisualServoMpc(config)
        )
        self.times, self.iterations, self.failures, self.iae = [], [], 0, 0.0
        # CasADi's solver call alone (the project's: its whole step).
        self.call_times = []

    def step(self, k):
        from model.polygon import polygon_state
        from model.prediction import euler_step

        ds_dt = drift(k * DT, self.N)
        x = polygon_state(self.s)
        if self.mode == "casadi":
            nu, elapsed, call, iters, ok = self.controller.solve(
                self.s, self.Z, self.x_desired, ds_dt, x
            )
        else:
            # The measured x~ is an input of both sides, as in the loop.
            nu, stats = self.controller.solve(
                self.s, self.Z, self.x_desired, ds_dt, x_tilde=x
            )
            elapsed, ok = stats.solve_time, stats.success
            iters = stats.iterations if self.mode != "ipopt" else stats.cost_evaluations
            call = elapsed
        self.times.append(elapsed)
        self.call_times.append(call)
        self.iterations.append(iters)
        self.failures += not ok
        self.iae += np.sum(np.abs(x - self.x_desired)) * DT
        h = DT / 10
        for _ in range(10):
            self.s, _ = euler_step(self.s, np.zeros(4), nu, self.Z, h, ds_dt)
            self.Z -= nu[2] * h


def run_case(mode, N, n, dof, steps):
    """One closed loop in this process; returns its figures."""
    import casadi  # noqa: F401  (both sides import both, for a fair RSS)
    import psutil

    import control.mpc  # noqa: F401  (imported before the baseline)
    import model.prediction  # noqa: F401

    baseline_rss = psutil.Process().memory_info().rss
    loop = _Loop(mode, N, n, dof)
    for k in range(steps):
        loop.step(k)
    times = np.array(loop.times)
    calls = np.array(loop.call_times)
    peak_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {
        "median": float(np.median(times)),
        "call_median": float(np.median(calls)),
        "p99": float(np.percentile(times, 99)),
        "max": float(times.max()),
        "missed": int(np.sum(times > DEADLINE)),
        "iterations": float(np.median(loop.iterations)),
        "failures": loop.failures,
        "peak_rss_mb": peak_kb / 1024,
        "solver_rss_mb": peak_kb / 1024 - baseline_rss / 2**20,
        "iae": loop.iae,
    }


def run_pair(mode, N, n, dof, steps):
    """The closed loops of ``mode`` and of CasADi in this process, a step
    of one then a step of the other, so that both meet the machine's load
    alike; returns the ratios of the mode's median step time to CasADi's
    median step and to its median solver call."""
    loops = _Loop(mode, N, n, dof), _Loop("casadi", N, n, dof)
    for k in range(steps):
        for loop in loops if k % 2 == 0 else loops[::-1]:
            loop.step(k)
    ours, casadi = loops
    median = float(np.median(ours.times))
    return median / float(np.median(casadi.times)), median / float(
        np.median(casadi.call_times)
    )


def in_process(pool, mode, N, n, dof, steps, function=run_case):
    return pool.apply(function, (mode, N, n, dof, steps))


def parse_sizes(text):
    sizes = []
    for item in text.split(";"):
        N, n, dof = (int(v) for v in item.split(","))
        sizes.append((N, n, dof))
    return sizes


def _median_and_range(values):
    """``"median (min-max)"`` of the paired ratios (the median alone for one)."""
    text = f"{np.median(values):.2f}"
    if len(values) > 1:
        text += f" ({min(values):.2f}-{max(values):.2f})"
    return text


def main(argv=None):
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=200, help="closed-loop steps")
    parser.add_argument(
        "--sizes",
        default="4,10,4;8,10,4;8,20,6;16,10,4",
        help="(N, n, dof) triples, ';'-separated",
    )
    parser.add_argument("--modes", default=",".join(MODES))
    parser.add_argument(
        "--rounds",
        type=int,
        default=3,
        help="paired runs of each mode with CasADi a size, for the ratio (3)",
    )
    parser.add_argument("--scale-vertices", default="8,16,32,64")
    parser.add_argument("--scale-horizons", default="10,20,40")
    parser.add_argument("--scale-modes", default="rti,ipopt")
    parser.add_argument("--scale-steps", type=int, default=100)
    parser.add_argument(
        "--deadline-steps", type=int, default=0, help="0: skip the deadline run"
    )
    parser.add_argument(
        "--blas-threads",
        type=int,
        default=1,
        help="OpenBLAS threads of every process (on a loaded 2-core machine "
        "a threaded 100 x 100 product waits tens of ms for its threads)",
    )
    args = parser.parse_args(argv)
    modes = args.modes.split(",")
    # The spawned processes inherit it before they import numpy.
    os.environ["OPENBLAS_NUM_THREADS"] = str(args.blas_threads)
    context = multiprocessing.get_context("spawn")
    print(f"# {platform.node()}: {machine_line()}")
    print(f"# steps {args.steps}, dt {DT} s, weights Q={Q}")
    print()
    print(
        "| N | n | dof | mode | median ms | p99 ms | ratio to CasADi's step "
        "(median; range) | ratio to CasADi's solver call | iterations | failures "
        "| peak RSS MB (solver part) | IAE | IAE vs CasADi |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for N, n, dof in parse_sizes(args.sizes):
        results = {}
        for mode in modes:
            with context.Pool(1) as pool:
                results[mode] = in_process(pool, mode, N, n, dof, args.steps)
        ratios = {mode: [] for mode in modes if mode != "casadi"}
        for k in range(args.rounds if "casadi" in modes else 0):
            for mode in list(ratios) if k % 2 == 0 else list(ratios)[::-1]:
                with context.Pool(1) as pool:
                    ratios[mode].append(
                        in_process(pool, mode, N, n, dof, args.steps, run_pair)
                    )
        reference = results.get("casadi")
        for mode, r in results.items():
            ratio = call_ratio = iae = "-"
            if reference is not None:
                ratio, call_ratio = (
                    _median_and_range(values)
                    for values in zip(*ratios.get(mode, [(1.0, 1.0)]), strict=True)
                )
                iae = f"{100 * (r['iae'] / reference['iae'] - 1):+.2f}%"
            median = f"{1e3 * r['median']:.2f}"
            if mode == "casadi":
                median += f" (call {1e3 * r['call_median']:.2f})"
            print(
                f"| {N} | {n} | {dof} | {mode} | {median} "
                f"| {1e3 * r['p99']:.2f} | {ratio} | {call_ratio} "
                f"| {r['iterations']:.0f} "
                f"| {r['failures']} "
                f"| {r['peak_rss_mb']:.0f} ({r['solver_rss_mb']:.0f}) "
                f"| {r['iae']:.4f} | {iae} |",
                flush=True,
            )
    vertices = [int(v) for v in args.scale_vertices.split(",") if v]
    horizons = [int(v) for v in args.scale_horizons.split(",") if v]
    if vertices and horizons:
        for mode in args.scale_modes.split(","):
            print()
            print(
                f"Median solve time [ms] of '{mode}', dof 4, "
                f"{args.scale_steps} steps (rows N, columns n)"
            )
            print()
            print("| N \\ n | " + " | ".join(str(n) for n in horizons) + " |")
            print("|---" * (len(horizons) + 1) + "|")
            for N in vertices:
                cells = []
                for n in horizons:
                    with context.Pool(1) as pool:
                        r = in_process(pool, mode, N, n, 4, args.scale_steps)
                    cells.append(f"{1e3 * r['median']:.2f}")
                print(f"| {N} | " + " | ".join(cells) + " |", flush=True)
    if args.deadline_steps:
        N, n, dof = parse_sizes(args.sizes)[0]
        with context.Pool(1) as pool:
            r = in_process(pool, "rti", N, n, dof, args.deadline_steps)
        print()
        print(
            f"Deadline run, rti, (N, n, dof) = ({N}, {n}, {dof}), "
            f"{args.deadline_steps} steps: median {1e3 * r['median']:.2f} ms, "
            f"p99 {1e3 * r['p99']:.2f} ms, max {1e3 * r['max']:.2f} ms, "
            f"missed 50 ms deadlines: {r['missed']}, failures: {r['failures']}"
        )


if __name__ == "__main__":
    main()
