"""The states' Jacobian of a plan of the NMPC's compiled horizon
(:mod:`model.fast_horizon`), in one kernel.

``d x~_k / d U`` by forward sensitivities: the vertices' sensitivities to
the commands, ``d s_{k+1} = (I + K dt D_k) d s_k + K dt L(s_k) d nu_k``
(``D_k`` the point flow's Jacobian, ``L`` the interaction matrices' free
columns, ``K`` the motion map), through the exact increments' derivatives
w.r.t. ``s_k`` and ``s_{k+1}``, summed along the horizon, and back through
the actuation lag. The numpy forms it is tested against are
:func:`model.fast_prediction.vertex_sensitivities` and
:func:`model.fast_increments.state_increment_jacobians`, composed by
``control.ocp``; as there, the results agree to rounding, not to the bit.
"""

import numpy as np

from model._jit import njit
from model.fast_horizon import HorizonModel

__all__ = ["horizon_state_jacobian"]

_EMPTY_MATRIX = np.zeros((0, 0))


@njit
def _state_jacobian(s, nus, Z, K, model, Jx, Phi, column, flowed, by_s, by_next, made):
    free, lag, dt = model.free, model.lag, model.dt
    n, N2 = nus.shape[0], s.shape[1]
    N, m = N2 // 2, free.size
    has_K = K.shape[0] > 0
    Phi[:] = 0.0
    Jx[:] = 0.0
    for k in range(n):
        vz, wx, wy, wz = nus[k, 2], nus[k, 3], nus[k, 4], nus[k, 5]
        a, turn = dt * vz / Z, dt * wz
        tilt_x, tilt_y = dt * wx, dt * wy
        sk, s_next = s[k], s[k + 1]
        # The twist's columns of the interaction matrices times dt.
        for i in range(m):
            for j in range(N):
                x, y = sk[2 * j], sk[2 * j + 1]
                component = free[i]
                if component == 0:
                    cx, cy = -dt / Z, 0.0
                elif component == 1:
                    cx, cy = 0.0, -dt / Z
                elif component == 2:
                    cx, cy = dt / Z * x, dt / Z * y
                elif component == 3:
                    cx, cy = dt * (x * y), dt * (1.0 + y * y)
                elif component == 4:
                    cx, cy = -dt * (1.0 + x * x), -dt * (x * y)
                else:
                    cx, cy = dt * y, -dt * x
                column[i, 2 * j], column[i, 2 * j + 1] = cx, cy
        # d s_{k+1} = (I + K D_k) d s_k (+ K L_k dt d nu_k at j = k).
        for j in range(k + 1):
            for i in range(m):
                if j < k:
                    v = Phi[k, j, i]
                    for q in range(N):
                        x, y = sk[2 * q], sk[2 * q + 1]
                        vx_, vy_ = v[2 * q], v[2 * q + 1]
                        flowed[2 * q] = (a + y * tilt_x - 2.0 * x * tilt_y) * vx_ + (
                            x * tilt_x + turn
                        ) * vy_
                        flowed[2 * q + 1] = (-y * tilt_y - turn) * vx_ + (
                            a + 2.0 * y * tilt_x - x * tilt_y
                        ) * vy_
                else:
                    v = Phi[k, j, i]  # zero: s_k does not depend on nu_k
                    flowed[:] = column[i]
                for p in range(N2):
                    moved = flowed[p]
                    if has_K:
                        moved = 0.0
                        for q in range(N2):
                            moved += K[p, q] * flowed[q]
                    Phi[k + 1, j, i, p] = v[p] + moved
        # The increment's derivatives w.r.t. s_k and s_{k+1}.
        A = E1 = E2 = eps1 = eps2 = change = 0.0
        for j in range(N):
            jn, jp = (j + 1) % N, (j - 1) % N
            x, y = sk[2 * j], sk[2 * j + 1]
            A += x * sk[2 * jn + 1] - y * sk[2 * jn]
            c = (1.0 if j < 2 else 0.0) - 2.0 / N
            E1 += c * x
            E2 += c * y
            eps1 += c * (s_next[2 * j] - x)
            eps2 += c * (s_next[2 * j + 1] - y)
            change += 0.5 * (
                (sk[2 * jn + 1] - sk[2 * jp + 1]) * (s_next[2 * j] - x)
                - (sk[2 * jn] - sk[2 * jp]) * (s_next[2 * j + 1] - y)
            )
        A *= 0.5
        T = E2 / E1
        log_change = change / A
        row_x, row_y = 2.0 * T * eps1 - eps2, -eps1
        for j in range(N):
            jn, jp = (j + 1) % N, (j - 1) % N
            c = (1.0 if j < 2 else 0.0) - 2.0 / N
            grad_x = 0.5 * (sk[2 * jn + 1] - sk[2 * jp + 1]) / A
            grad_y = -0.5 * (sk[2 * jn] - sk[2 * jp]) / A
            by_next[0, 2 * j], by_next[0, 2 * j + 1] = 1.0 / N, 0.0
            by_next[1, 2 * j], by_next[1, 2 * j + 1] = 0.0, 1.0 / N
            by_next[2, 2 * j], by_next[2, 2 * j + 1] = grad_x, grad_y
            by_next[3, 2 * j], by_next[3, 2 * j + 1] = -T * c / E1, c / E1
            # delta_{j-1} - delta_{j+1}, times 0.5 i / A.
            u = (s_next[2 * jp] - sk[2 * jp]) - (s_next[2 * jn] - sk[2 * jn])
            w = (s_next[2 * jp + 1] - sk[2 * jp + 1]) - (
                s_next[2 * jn + 1] - sk[2 * jn + 1]
            )
            for r in range(4):
                by_s[r, 2 * j] = -by_next[r, 2 * j]
                by_s[r, 2 * j + 1] = -by_next[r, 2 * j + 1]
            by_s[2, 2 * j] += -0.5 * w / A - log_change * grad_x
            by_s[2, 2 * j + 1] += 0.5 * u / A - log_change * grad_y
            by_s[3, 2 * j] += row_x * c / (E1 * E1)
            by_s[3, 2 * j + 1] += row_y * c / (E1 * E1)
        # x~_{k+1} = x~_k + increment(s_k, s_{k+1}).
        for j in range(k + 1):
            for i in range(m):
                for r in range(4):
                    total = 0.0
                    for p in range(N2):
                        total += (
                            Phi[k, j, i, p] * by_s[r, p]
                            + Phi[k + 1, j, i, p] * by_next[r, p]
                        )
                    Jx[j * m + i, 4 * (k + 1) + r] = Jx[j * m + i, 4 * k + r] + total
        for j in range(k + 1, n):
            for i in range(m):
                for r in range(4):
                    Jx[j * m + i, 4 * (k + 1) + r] = Jx[j * m + i, 4 * k + r]
    if lag.shape[0] > 0:
        # d x~ / d U = d x~ / d(made) d(made) / dU, made = lag U + ...
        made[:] = Jx
        for j in range(n):
            for i in range(m):
                for col in range(Jx.shape[1]):
                    total = 0.0
                    for jj in range(j, n):
                        total += lag[jj, j] * made[jj * m + i, col]
                    Jx[j * m + i, col] = total


def horizon_state_jacobian(s_traj, nus, Z, motion_map, model: HorizonModel):
    """``d x~_k / d U`` of one plan, compiled: ``(n m, (n + 1) 4)``, column
    ``4 k + a`` the derivative of ``x~_k[a]``, row ``m j + i`` w.r.t.
    command ``j``'s free component ``i``.

    Args:
        s_traj: ``(n + 1, N, 2)`` vertices of
            :func:`model.fast_horizon.horizon_evaluations`.
        nus: ``(n, 6)`` its twists; Z: depth [m].
        motion_map: ``(2N, 2N)`` or None.
        model: the OCP's :class:`model.fast_horizon.HorizonModel`.
    """
    s = np.ascontiguousarray(s_traj).reshape(nus.shape[0] + 1, -1)
    n, m, N2 = nus.shape[0], model.free.size, s.shape[1]
    Jx = np.empty((n * m, 4 * (n + 1)))
    # Scratch, allocated here (so that tracemalloc sees it): the vertices'
    # sensitivities, the twist's columns, a flowed sensitivity, the
    # increment's derivatives and the Jacobian before the lag.
    scratch = (
        np.empty((n + 1, n, m, N2)),
        np.empty((m, N2)),
        np.empty(N2),
        np.empty((4, N2)),
        np.empty((4, N2)),
        np.empty_like(Jx),
    )
    K = _EMPTY_MATRIX if motion_map is None else motion_map
    _state_jacobian(s, nus, float(Z), K, model, Jx, *scratch)
    return Jx
