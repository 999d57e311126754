"""An ArduPilot-style cascaded P/PID velocity controller for the quadrotor.

The paper's drone flies ArduPilot in velocity mode (sections "Multirotor
Low-Level Control" and "Multirotor Under-actuation" of the paper): the
NMPC's velocity, mapped to the heading frame H
by ``model.frames.level_twist_to_heading_command``, is tracked by cascaded
loops, as ArduCopter's ``AC_PosControl`` and ``AC_AttitudeControl``:

1. the command is shaped by a first-order reference model whose
   acceleration is limited (ArduPilot's input shaping and PSC_ACC*_MAX),
   giving a reference velocity ``v_ref_H`` and its acceleration
   ``a_ref_H``;
2. velocity PI in H plus feed-forward ``a_ref_H`` and the plant's drag at
   ``v_ref_H`` -> desired acceleration ``a_des_H``;
3. ``a_des_H`` -> desired roll, pitch (limited to ``max_tilt``) and
   collective thrust (with ArduPilot's tilt "angle boost");
4. attitude P on roll and pitch, yaw commanded as a rate -> desired body
   rates ``w_des_B`` (limited);
5. body-rate PID (derivative filtered) -> angular acceleration -> torques
   ``tau_B = I alpha``;
6. the mixer, the inverse of the plant's rotor allocation -> four
   propeller forces, saturated to the rotor limits.

All maths is scalar-generic (``float``, ``AutoDiffXd``, ``Expression``):
limits use ``pydrake.math.min/max``.
"""

import dataclasses
import math

import numpy as np
from pydrake.math import RollPitchYaw_
from pydrake.math import max as scalar_max
from pydrake.math import min as scalar_min

from model._validation import require_number_fields
from model.frames import rotation_z, scalar_type
from model.quadrotor import float_values as _floats
from model.quadrotor import saturate

__all__ = [
    "CASCADED_PID_STATE_FIELDS",
    "CascadedPidGains",
    "cascaded_pid_outputs",
    "float_cascaded_pid_outputs",
]

# The controller's state's layout.
CASCADED_PID_STATE_FIELDS = (
    # Shaped reference velocity, in H [m/s].
    "v_ref_x", "v_ref_y", "v_ref_z",
    # Integral terms of the velocity loop, in H [m/s^2].
    "i_vel_x", "i_vel_y", "i_vel_z",
    # Integral terms of the rate loop, in B [rad/s^2].
    "i_rate_x", "i_rate_y", "i_rate_z",
    # Low-pass filtered body-rate error, for the D term [rad/s].
    "filtered_rate_error_x", "filtered_rate_error_y",
    "filtered_rate_error_z",
)  # fmt: skip

# Rate at which an integral term beyond its limit is pulled back
# (back-calculation anti-windup) [1/s].
_ANTI_WINDUP_RATE = 10.0


@dataclasses.dataclass
class CascadedPidGains:
    """Gains and limits of the cascaded controller
    (``systems.cascaded_pid.CascadedPidController_``).

    The defaults are tuned for ``QuadrotorParams.iris()`` (1.5 kg, thrust
    to weight 1.9, no motor lag modelled). The loops are separated in
    bandwidth by about 3x, inner to outer:

    - rate loop: ``kp = 25 /s`` (closed-loop poles near -50 /s with the
      D filter), ``ki = kp`` (PI zero at 1 /s, a slow pole with a small
      residue), a light D (0.02) filtered at 20 ms (the role of
      ArduPilot's ATC_RAT_*_FLTD); yaw ``kp = 6 /s``, ``ki = 1 /s^2`` (zero at
      0.17 /s, so a 0.5 rad/s step overshoots ~2 %);
    - attitude P: 8 /s (ArduPilot's ATC_ANG_RLL_P default is 4.5 with
      real motor lag; no lag here allows more);
    - velocity: ``kp = 3 /s`` horizontally (ArduPilot PSC_VELXY_P = 2)
      and 5 /s vertically (PSC_VELZ_P = 5), ``ki = 2 /s^2`` and
      ``4 /s^2``, at or below critical damping of the disturbance
      response (``ki <= kp^2 / 4``), so a gust of 20 % of the weight is
      rejected within 0.1 m/s in ~3 s;
    - input shaping: 0.4 s horizontally and 0.3 s vertically, so a
      1 m/s step asks at most ~2.5 m/s^2 (about 15 deg of tilt) and
      ~3.3 m/s^2 vertically, clear of the rotor limits;
    - limits: 30 deg tilt in roll and in pitch (ArduPilot ANGLE_MAX),
      200 deg/s roll and pitch rate, 90 deg/s yaw rate, integral terms
      at 5 m/s^2 and 10 rad/s^2 (ArduPilot's IMAX);
    - optionally a region the desired roll and pitch stay in together,
      ``(|roll| / tilt_region_roll)^q + (|pitch| / tilt_region_pitch)^q
      <= 1`` with ``q = tilt_region_exponent``, made by cutting the pitch:
      the roll holds the vehicle against a lateral force and turns it,
      the pitch only changes its speed along its heading (for a camera
      whose view tolerates less tilt in both axes at once than in either;
      infinite by default: no region).

    Raises:
        ValueError: naming the field, if a value is not finite, a gain is
            negative, or a time constant or limit is not positive.
    """

    velocity_shaping_time_constant_xy: float = 0.4  # [s]
    velocity_shaping_time_constant_z: float = 0.3  # [s]
    # Limits of the shaped reference's acceleration, horizontal (each axis)
    # and vertical (ArduPilot's PSC_ACCXY_MAX, PSC_ACCZ_MAX) [m/s^2].
    max_acceleration_xy: float = 2.5
    max_acceleration_z: float = 3.5
    velocity_kp_xy: float = 3.0  # [1/s]
    velocity_ki_xy: float = 2.0  # [1/s^2]
    velocity_kp_z: float = 5.0  # [1/s]
    velocity_ki_z: float = 4.0  # [1/s^2]
    velocity_integral_limit: float = 5.0  # |integral term| [m/s^2]
    max_tilt: float = math.radians(30.0)  # roll and pitch, each [rad]
    attitude_kp: float = 8.0  # roll and pitch angle -> rate [1/s]
    max_roll_pitch_rate: float = math.radians(200.0)  # [rad/s]
    max_yaw_rate: float = math.radians(90.0)  # [rad/s]
    rate_kp_roll_pitch: float = 25.0  # [1/s]
    rate_ki_roll_pitch: float = 25.0  # [1/s^2]
    rate_kd_roll_pitch: float = 0.02  # [-]
    rate_kp_yaw: float = 6.0  # [1/s]
    rate_ki_yaw: float = 1.0  # [1/s^2]
    rate_kd_yaw: float = 0.0  # [-]
    rate_derivative_filter_time_constant: float = 0.02  # [s]
    rate_integral_limit: float = 10.0  # |integral term| [rad/s^2]
    # The joint roll-pitch region (see above): the roll at which no pitch
    # is left [rad], the pitch allowed at zero roll [rad], the exponent [-].
    tilt_region_roll: float = math.inf
    tilt_region_pitch: float = math.inf
    tilt_region_exponent: float = 2.0

    def __post_init__(self):
        self.validate()

    def validate(self):
        """Checks every field (see the class docstring).

        Raises:
            ValueError: naming the first bad field.
        """
        require_number_fields(
            self, "CascadedPidGains", ("tilt_region_roll", "tilt_region_pitch")
        )
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            strictly = (
                "time_constant" in field.name
                or "limit" in field.name
                or field.name.startswith("max_")
                or field.name.startswith("tilt_region")
                or field.name.endswith("_kp")
                or "_kp_" in field.name
            )
            if value < 0 or (strictly and value == 0):
                raise ValueError(
                    f"CascadedPidGains.{field.name} must be "
                    f"{'positive' if strictly else 'non-negative'}, "
                    f"got {value!r}"
                )
        if self.max_tilt >= math.pi / 2:
            raise ValueError(
                f"CascadedPidGains.max_tilt must be below pi/2, got {self.max_tilt!r}"
            )
        if self.tilt_region_exponent < 1.0:
            raise ValueError(
                "CascadedPidGains.tilt_region_exponent must be at least 1, got "
                f"{self.tilt_region_exponent!r}"
            )


def _anti_windup(integral, limit):
    """Back-calculation: pulls an integral term back inside +-limit."""
    return -_ANTI_WINDUP_RATE * (integral - saturate(integral, -limit, limit))


def cascaded_pid_outputs(controller_state, command, plant_state, gains, params):
    """The controller's output and its state's time derivative.

    Args:
        controller_state: ``(12,)`` in :data:`CASCADED_PID_STATE_FIELDS` layout.
        command: ``(4,)`` ``[vx_H, vy_H, vz_H, yaw_rate]`` [m/s, rad/s].
        plant_state: ``(12,)`` in ``model.quadrotor.STATE_FIELDS`` layout.
        gains: the :class:`CascadedPidGains`.
        params: the plant's ``QuadrotorParams`` (the model the
            feed-forward and the mixer invert).

    Returns:
        ``(propeller_force (4,), controller_state_dot (12,))``.
    """
    if scalar_type(controller_state, command, plant_state) is float:
        return float_cascaded_pid_outputs(
            controller_state, command, plant_state, gains, params
        )
    return _generic_cascaded_pid_outputs(
        controller_state, command, plant_state, gains, params
    )


def _clip(value, lower, upper):
    """``min(max(value, lower), upper)`` for floats, inline-cheap."""
    return lower if value < lower else upper if value > upper else value


def _anti_windup_float(integral, limit):
    """:func:`_anti_windup` for a float."""
    if integral > limit:
        return -_ANTI_WINDUP_RATE * (integral - limit)
    if integral < -limit:
        return -_ANTI_WINDUP_RATE * (integral + limit)
    return 0.0


def float_cascaded_pid_outputs(controller_state, command, plant_state, g, params):
    """:func:`cascaded_pid_outputs` for float data, in scalar Python (the
    closed loop's hot path; equal to the generic form to rounding,
    tests/test_cascaded_pid.py). The body rates are ``E(roll, pitch)
    rpyDt``, as Drake's ``RollPitchYaw`` maps them. The three axes are
    written out: the loops cost more than the arithmetic."""
    (
        v_ref_x,
        v_ref_y,
        v_ref_z,
        i_vel_x,
        i_vel_y,
        i_vel_z,
        i_rate_x,
        i_rate_y,
        i_rate_z,
        filt_x,
        filt_y,
        filt_z,
    ) = _floats(controller_state)
    cmd_x, cmd_y, cmd_z, cmd_yaw = _floats(command)
    _, _, _, roll, pitch, yaw, vx, vy, vz, rd, pd, yd = _floats(plant_state)
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    p = params
    mass = p.mass

    # 1.-2. Input shaping, velocity PI and feed-forward in H.
    tau_xy, tau_z = (
        g.velocity_shaping_time_constant_xy,
        g.velocity_shaping_time_constant_z,
    )
    a_xy, a_z = g.max_acceleration_xy, g.max_acceleration_z
    a_ref_x = _clip((cmd_x - v_ref_x) / tau_xy, -a_xy, a_xy)
    a_ref_y = _clip((cmd_y - v_ref_y) / tau_xy, -a_xy, a_xy)
    a_ref_z = _clip((cmd_z - v_ref_z) / tau_z, -a_z, a_z)
    e_x = v_ref_x - (cy * vx + sy * vy)
    e_y = v_ref_y - (-sy * vx + cy * vy)
    e_z = v_ref_z - vz
    kp_xy, kp_z = g.velocity_kp_xy, g.velocity_kp_z
    f0 = a_ref_x + p.drag_x / mass * v_ref_x + kp_xy * e_x + i_vel_x
    f1 = a_ref_y + p.drag_y / mass * v_ref_y + kp_xy * e_y + i_vel_y
    f2 = a_ref_z + p.drag_z / mass * v_ref_z + kp_z * e_z + i_vel_z + p.gravity
    ki_xy, ki_z = g.velocity_ki_xy, g.velocity_ki_z
    limit = g.velocity_integral_limit
    i_vel_dot_x = ki_xy * e_x + _anti_windup_float(i_vel_x, limit)
    i_vel_dot_y = ki_xy * e_y + _anti_windup_float(i_vel_y, limit)
    i_vel_dot_z = ki_z * e_z + _anti_windup_float(i_vel_z, limit)

    # 3.-4. Tilt, angle-boosted thrust, attitude P; targets mapped to B.
    max_tilt = g.max_tilt
    pitch_des = _clip(math.atan2(f0, f2), -max_tilt, max_tilt)
    roll_des = _clip(math.atan2(-f1, math.sqrt(f0 * f0 + f2 * f2)), -max_tilt, max_tilt)
    if g.tilt_region_pitch < math.inf:
        q = g.tilt_region_exponent
        rest = 1.0 - (abs(roll_des) / g.tilt_region_roll) ** q
        limit = g.tilt_region_pitch * rest ** (1.0 / q) if rest > 0.0 else 0.0
        pitch_des = _clip(pitch_des, -limit, limit)
    thrust = mass * f2 / _clip(cr * cp, math.cos(max_tilt) ** 2, 1.0)
    r_des = g.attitude_kp * (roll_des - roll)
    p_des = g.attitude_kp * (pitch_des - pitch)
    max_rp, max_yaw = g.max_roll_pitch_rate, g.max_yaw_rate
    y_des = _clip(cmd_yaw, -max_yaw, max_yaw)

    # 5. Body-rate PID; D on the low-pass filtered error.
    error_x = _clip(r_des - y_des * sp, -max_rp, max_rp) - (rd - yd * sp)
    error_y = _clip(p_des * cr + y_des * sr * cp, -max_rp, max_rp) - (
        pd * cr + yd * sr * cp
    )
    error_z = _clip(-p_des * sr + y_des * cr * cp, -max_yaw, max_yaw) - (
        -pd * sr + yd * cr * cp
    )
    tau_d = g.rate_derivative_filter_time_constant
    filt_dot_x = (error_x - filt_x) / tau_d
    filt_dot_y = (error_y - filt_y) / tau_d
    filt_dot_z = (error_z - filt_z) / tau_d
    kp_rp, kd_rp, kp_yaw = g.rate_kp_roll_pitch, g.rate_kd_roll_pitch, g.rate_kp_yaw
    alpha_x = kp_rp * error_x + i_rate_x + kd_rp * filt_dot_x
    alpha_y = kp_rp * error_y + i_rate_y + kd_rp * filt_dot_y
    alpha_z = kp_yaw * error_z + i_rate_z + g.rate_kd_yaw * filt_dot_z
    ki_rp, limit = g.rate_ki_roll_pitch, g.rate_integral_limit
    i_rate_dot_x = ki_rp * error_x + _anti_windup_float(i_rate_x, limit)
    i_rate_dot_y = ki_rp * error_y + _anti_windup_float(i_rate_y, limit)
    i_rate_dot_z = g.rate_ki_yaw * error_z + _anti_windup_float(i_rate_z, limit)

    # 6. tau = I alpha, then the mixer.
    Ixy, Ixz, Iyz = p.inertia_xy, p.inertia_xz, p.inertia_yz
    kF, L = p.force_constant, p.arm_length
    collective = thrust / (4.0 * kF)
    roll_part = (p.inertia_xx * alpha_x + Ixy * alpha_y + Ixz * alpha_z) / (
        2.0 * L * kF
    )
    pitch_part = (Ixy * alpha_x + p.inertia_yy * alpha_y + Iyz * alpha_z) / (
        2.0 * L * kF
    )
    yaw_part = (Ixz * alpha_x + Iyz * alpha_y + p.inertia_zz * alpha_z) / (
        4.0 * p.moment_constant
    )
    lower, upper = p.min_propeller_force, p.max_propeller_force
    u = np.array(
        [
            _clip(collective - pitch_part + yaw_part, lower, upper),
            _clip(collective + roll_part - yaw_part, lower, upper),
            _clip(collective + pitch_part + yaw_part, lower, upper),
            _clip(collective - roll_part - yaw_part, lower, upper),
        ]
    )
    return u, np.array(
        [
            a_ref_x, a_ref_y, a_ref_z,
            i_vel_dot_x, i_vel_dot_y, i_vel_dot_z,
            i_rate_dot_x, i_rate_dot_y, i_rate_dot_z,
            filt_dot_x, filt_dot_y, filt_dot_z,
        ]
    )  # fmt: skip


def _generic_cascaded_pid_outputs(
    controller_state, command, plant_state, gains, params
):
    """:func:`cascaded_pid_outputs` for any scalar type."""
    roll, pitch, yaw = plant_state[3:6]
    g = gains
    rpy = RollPitchYaw_[scalar_type(controller_state, command, plant_state)](
        plant_state[3:6]
    )
    v_ref_H = controller_state[0:3]
    i_vel_H = controller_state[3:6]
    i_rate_B = controller_state[6:9]
    filtered_rate_error_B = controller_state[9:12]

    # 1. Input shaping of the commanded velocity.
    tau_shape = np.array(
        [
            g.velocity_shaping_time_constant_xy,
            g.velocity_shaping_time_constant_xy,
            g.velocity_shaping_time_constant_z,
        ]
    )
    a_max = (g.max_acceleration_xy, g.max_acceleration_xy, g.max_acceleration_z)
    a_ref_H = np.array(
        [
            saturate([a], -limit, limit)[0]
            for a, limit in zip(
                (np.asarray(command[0:3]) - v_ref_H) / tau_shape, a_max, strict=True
            )
        ]
    )

    # 2. Velocity PI + feed-forward in H (yaw-only rotation of W).
    R_WH = rotation_z(yaw)
    v_WB_H = R_WH.T @ plant_state[6:9]
    velocity_error_H = v_ref_H - v_WB_H
    kp_vel = np.array([g.velocity_kp_xy, g.velocity_kp_xy, g.velocity_kp_z])
    ki_vel = np.array([g.velocity_ki_xy, g.velocity_ki_xy, g.velocity_ki_z])
    drag_per_mass = np.array([params.drag_x, params.drag_y, params.drag_z])
    drag_per_mass = drag_per_mass / params.mass
    a_des_H = a_ref_H + drag_per_mass * v_ref_H + kp_vel * velocity_error_H + i_vel_H
    i_vel_H_dot = ki_vel * velocity_error_H + _anti_windup(
        i_vel_H, g.velocity_integral_limit
    )

    # 3. Desired roll and pitch tilt the thrust along a_des_H + g z_H:
    # z_B = [cr sp, -sr, cr cp] in H.
    f_H = a_des_H + np.array([0.0, 0.0, params.gravity])
    pitch_des = np.arctan2(f_H[0], f_H[2])
    roll_des = np.arctan2(-f_H[1], np.sqrt(f_H[0] ** 2 + f_H[2] ** 2))
    roll_des, pitch_des = saturate([roll_des, pitch_des], -g.max_tilt, g.max_tilt)
    if g.tilt_region_pitch < math.inf:
        # The joint region, by the pitch: the limit the roll leaves it.
        q = g.tilt_region_exponent
        rest = 1.0 - (abs(roll_des) / g.tilt_region_roll) ** q
        limit = g.tilt_region_pitch * scalar_max(rest, 0.0) ** (1.0 / q)
        pitch_des = scalar_min(scalar_max(pitch_des, -limit), limit)
    # Collective thrust, boosted by the actual tilt (ArduPilot's angle
    # boost), floored at the boost of the tilt limit in both axes.
    cos_tilt = saturate([np.cos(roll) * np.cos(pitch)], math.cos(g.max_tilt) ** 2, 1.0)[
        0
    ]
    thrust = params.mass * f_H[2] / cos_tilt

    # 4. Attitude P, yaw as a rate; the Euler-rate target mapped to B.
    rpyDt_des = np.array(
        [
            g.attitude_kp * (roll_des - roll),
            g.attitude_kp * (pitch_des - pitch),
            saturate([command[3]], -g.max_yaw_rate, g.max_yaw_rate)[0],
        ]
    )
    w_des_B = rpy.CalcAngularVelocityInChildFromRpyDt(rpyDt_des)
    w_des_B = np.concatenate(
        [
            saturate(w_des_B[0:2], -g.max_roll_pitch_rate, g.max_roll_pitch_rate),
            saturate(w_des_B[2:3], -g.max_yaw_rate, g.max_yaw_rate),
        ]
    )

    # 5. Body-rate PID; D on the low-pass filtered error.
    w_WB_B = rpy.CalcAngularVelocityInChildFromRpyDt(plant_state[9:12])
    rate_error_B = w_des_B - w_WB_B
    tau_d = g.rate_derivative_filter_time_constant
    filtered_rate_error_dot = (rate_error_B - filtered_rate_error_B) / tau_d
    kp_rate = np.array([g.rate_kp_roll_pitch, g.rate_kp_roll_pitch, g.rate_kp_yaw])
    ki_rate = np.array([g.rate_ki_roll_pitch, g.rate_ki_roll_pitch, g.rate_ki_yaw])
    kd_rate = np.array([g.rate_kd_roll_pitch, g.rate_kd_roll_pitch, g.rate_kd_yaw])
    alpha_des_B = kp_rate * rate_error_B + i_rate_B + kd_rate * filtered_rate_error_dot
    i_rate_B_dot = ki_rate * rate_error_B + _anti_windup(
        i_rate_B, g.rate_integral_limit
    )
    tau_B = params.inertia() @ alpha_des_B

    # 6. Mixer: the inverse of the plant's allocation
    # [T, Mx, My, Mz] = [kF sum(u), L kF (u1 - u3), L kF (u2 - u0),
    #                    kM (u0 - u1 + u2 - u3)].
    kF, kM, L = params.force_constant, params.moment_constant, params.arm_length
    collective = thrust / (4.0 * kF)
    roll_part = tau_B[0] / (2.0 * L * kF)
    pitch_part = tau_B[1] / (2.0 * L * kF)
    yaw_part = tau_B[2] / (4.0 * kM)
    u = np.array(
        [
            collective - pitch_part + yaw_part,
            collective + roll_part - yaw_part,
            collective + pitch_part + yaw_part,
            collective - roll_part - yaw_part,
        ]
    )
    u = saturate(u, params.min_propeller_force, params.max_propeller_force)
    return u, np.concatenate(
        [a_ref_H, i_vel_H_dot, i_rate_B_dot, filtered_rate_error_dot]
    )
