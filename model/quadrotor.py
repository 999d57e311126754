"""The quadrotor's physical constants and its Newton-Euler dynamics.

The pure core of ``systems/quadrotor_plant.py`` (Drake's
``QuadrotorPlant`` layout, see there): :class:`QuadrotorParams`, the
scalar-generic :func:`quadrotor_time_derivatives` with its scalar-Python
float path, and :func:`saturate`.
"""

import dataclasses
import math

import numpy as np
from pydrake.math import RollPitchYaw_
from pydrake.math import max as scalar_max
from pydrake.math import min as scalar_min

from model._validation import require_number_fields
from model.frames import scalar_type

__all__ = [
    "STATE_FIELDS",
    "PHYSICAL_PARAMETER_FIELDS",
    "QuadrotorParams",
    "inertia_matrix",
    "quadrotor_time_derivatives",
    "float_quadrotor_time_derivatives",
    "float_saturate",
    "float_values",
    "saturate",
]

# The state's layout: p_WB_W [m], Drake's RollPitchYaw of R_WB [rad] and
# their time derivatives.
STATE_FIELDS = (
    "x", "y", "z", "roll", "pitch", "yaw",
    "xdot", "ydot", "zdot", "rolldot", "pitchdot", "yawdot",
)  # fmt: skip

# The layout of the plant Context's numeric parameter.
PHYSICAL_PARAMETER_FIELDS = (
    "mass", "inertia_xx", "inertia_yy", "inertia_zz",
    "inertia_xy", "inertia_xz", "inertia_yz",
    "drag_x", "drag_y", "drag_z",
)  # fmt: skip


class _NamedEntries:
    """The entries of a vector as attributes, by field name (any scalar
    type)."""

    def __init__(self, fields, values):
        for name, value in zip(fields, values, strict=True):
            setattr(self, name, value)


@dataclasses.dataclass
class QuadrotorParams:
    """Physical constants of a "+" quadrotor (Drake's rotor layout).

    The defaults are the 3DR Iris of :meth:`iris`, the paper's vehicle, for
    which ``CascadedPidGains()`` is tuned; :meth:`drake_default` gives the
    constants of ``pydrake.examples.QuadrotorPlant()``.

    Raises:
        ValueError: naming the field, if a value is not finite (the force
            limits may be infinite), a mass, length, constant or principal
            inertia is not positive, the inertia is not positive definite,
            a drag is negative or the force limits are not ordered.
    """

    mass: float = 1.5  # [kg]
    inertia_xx: float = 0.029125  # about x_B through the centre of mass [kg m^2]
    inertia_yy: float = 0.029125  # [kg m^2]
    inertia_zz: float = 0.055225  # [kg m^2]
    inertia_xy: float = 0.0  # product of inertia [kg m^2]
    inertia_xz: float = 0.0  # [kg m^2]
    inertia_yz: float = 0.0  # [kg m^2]
    arm_length: float = 0.255  # centre of mass to each rotor [m]
    force_constant: float = 1.0  # rotor thrust per unit input, kF [N/input]
    moment_constant: float = 0.06  # rotor torque per unit input, kM [N m/input]
    drag_x: float = 0.56  # linear drag along x_B [N s/m]
    drag_y: float = 0.56  # linear drag along y_B [N s/m]
    drag_z: float = 0.0  # linear drag along z_B [N s/m]
    min_propeller_force: float = 0.0  # per-rotor input floor [input]
    max_propeller_force: float = 7.07  # per-rotor input ceiling [input]
    gravity: float = 9.81  # [m/s^2], Drake's QuadrotorPlant value

    def __post_init__(self):
        self.validate()

    def validate(self):
        """Checks every field (see the class docstring).

        Raises:
            ValueError: naming the first bad field.
        """
        require_number_fields(
            self,
            "QuadrotorParams",
            infinite_allowed=("min_propeller_force", "max_propeller_force"),
        )
        for name in (
            "mass",
            "inertia_xx",
            "inertia_yy",
            "inertia_zz",
            "arm_length",
            "force_constant",
            "moment_constant",
            "gravity",
        ):
            if getattr(self, name) <= 0:
                raise ValueError(
                    f"QuadrotorParams.{name} must be positive, "
                    f"got {getattr(self, name)!r}"
                )
        if np.linalg.eigvalsh(self.inertia())[0] <= 0:
            raise ValueError(
                "QuadrotorParams.inertia_xy/xz/yz make the inertia not "
                f"positive definite: {self.inertia().tolist()}"
            )
        for name in ("drag_x", "drag_y", "drag_z"):
            if getattr(self, name) < 0:
                raise ValueError(
                    f"QuadrotorParams.{name} must be non-negative, "
                    f"got {getattr(self, name)!r}"
                )
        if not self.min_propeller_force < self.max_propeller_force:
            raise ValueError(
                "QuadrotorParams.max_propeller_force must exceed "
                f"min_propeller_force, got {self.max_propeller_force!r} <= "
                f"{self.min_propeller_force!r}"
            )

    def inertia(self):
        """The 3 x 3 inertia about the centre of mass, in B [kg m^2]."""
        return inertia_matrix(self)

    def hover_propeller_force(self):
        """The per-rotor input that holds the drone level [input]."""
        return self.mass * self.gravity / (4.0 * self.force_constant)

    def physical_parameters(self):
        """The Context's numeric parameter vector (in
        :data:`PHYSICAL_PARAMETER_FIELDS` order)."""
        return np.array([getattr(self, name) for name in PHYSICAL_PARAMETER_FIELDS])

    @staticmethod
    def drake_default():
        """``pydrake.examples.QuadrotorPlant()``'s constants, no saturation.

        From ``RobotLocomotion/drake: examples/quadrotor/quadrotor_plant.cc``
        (Drake 1.51):
        m = 0.775 kg, L = 0.15 m, I = diag(0.0015, 0.0025, 0.0035) kg m^2,
        kF = 1, kM = 0.0245, g = 9.81 m/s^2; Drake models no drag and no
        rotor limits.
        """
        return QuadrotorParams(
            mass=0.775,
            inertia_xx=0.0015,
            inertia_yy=0.0025,
            inertia_zz=0.0035,
            arm_length=0.15,
            force_constant=1.0,
            moment_constant=0.0245,
            drag_x=0.0,
            drag_y=0.0,
            drag_z=0.0,
            min_propeller_force=-math.inf,
            max_propeller_force=math.inf,
            gravity=9.81,
        )

    @staticmethod
    def iris():
        """A 3DR Iris-class vehicle (about 1.5 kg), the paper's platform.

        Numbers from PX4's Gazebo Iris model
        (``PX4/PX4-SITL_gazebo-classic: models/iris/iris.sdf.jinja``):
        base mass 1.5 kg, inertia (0.029125, 0.029125, 0.055225) kg m^2,
        rotors at (+-0.13, +-0.22/0.20) m, so 0.255 m from the centre
        (used here as the arm of Drake's "+" layout), motorConstant
        5.84e-6 N s^2 and maxRotVelocity 1100 rad/s, so at most
        5.84e-6 * 1100^2 = 7.07 N a rotor (thrust to weight 1.9),
        momentConstant 0.06 m, rotorDragCoefficient 1.75e-4 N s^2 / m per
        rotor at the hover speed sqrt(1.5 * 9.81 / (4 * 5.84e-6)) = 794
        rad/s, so 4 * 1.75e-4 * 794 = 0.56 N s/m of horizontal drag in
        B. PX4 models no vertical rotor drag. The input is the force
        (kF = 1). These are the defaults of the dataclass.
        """
        return QuadrotorParams()


def saturate(value, lower, upper):
    """Elementwise ``min(max(value, lower), upper)``, scalar-generic.

    The bounds are constants (``float``); an infinite bound is no bound, so
    symbolic expressions carry no ``min``/``max`` with infinities.
    """
    value = np.asarray(value)
    if value.dtype != object:
        return np.clip(value, lower, upper)
    if lower > -math.inf:
        value = np.array([scalar_max(v, lower) for v in value])
    if upper < math.inf:
        value = np.array([scalar_min(v, upper) for v in value])
    return value


def float_values(values) -> list:
    """``values`` (a float array or a sequence of numbers) as a list of
    Python numbers: the float paths' input, cheap for an array."""
    if isinstance(values, np.ndarray):
        return values.tolist()
    return [float(v) for v in values]


def float_saturate(values, lower: float, upper: float) -> list:
    """:func:`saturate` for float data, as a list (the float paths')."""
    return [
        lower if v < lower else upper if v > upper else v for v in float_values(values)
    ]


def inertia_matrix(p):
    """The 3 x 3 inertia about the centre of mass, in B [kg m^2].

    Args:
        p: anything with the fields ``inertia_xx`` ... ``inertia_yz``: a
            :class:`QuadrotorParams` or a ``QuadrotorPhysicalParameters``
            view (whose entries may be ``AutoDiffXd`` or ``Expression``).
    """
    return np.array(
        [
            [p.inertia_xx, p.inertia_xy, p.inertia_xz],
            [p.inertia_xy, p.inertia_yy, p.inertia_yz],
            [p.inertia_xz, p.inertia_yz, p.inertia_zz],
        ]
    )


def _solve_symmetric_3x3(M, b):
    """``M^-1 b`` for a symmetric 3 x 3 ``M`` by its adjugate (generic)."""
    a, d, e = M[0, 0], M[0, 1], M[0, 2]
    bb, f = M[1, 1], M[1, 2]
    c = M[2, 2]
    adjugate = np.array(
        [
            [bb * c - f * f, e * f - d * c, d * f - e * bb],
            [e * f - d * c, a * c - e * e, d * e - a * f],
            [d * f - e * bb, d * e - a * f, a * bb - d * d],
        ]
    )
    determinant = a * adjugate[0, 0] + d * adjugate[0, 1] + e * adjugate[0, 2]
    return adjugate @ b / determinant


# Below this |cos(pitch)| the float path defers to Drake's RollPitchYaw,
# which raises near gimbal lock (about 0.46 degrees).
_GIMBAL_LOCK_COS = 0.01


def quadrotor_time_derivatives(state, u, physical, params, f_disturbance_W):
    """Newton-Euler time derivative of the quadrotor state.

    For float data the arithmetic is :func:`_float_time_derivatives`'s
    (scalar Python, the closed loop's hot path; equal to this function's
    generic form to rounding, tests/test_quadrotor_plant.py); otherwise,
    and near gimbal lock, the generic form below.

    Args:
        state: ``(12,)`` in :data:`STATE_FIELDS` layout.
        u: ``(4,)`` rotor inputs, already saturated [input].
        physical: ``(10,)`` in :data:`PHYSICAL_PARAMETER_FIELDS` layout
            (mass [kg], inertia [kg m^2], drag [N s/m]).
        params: the :class:`QuadrotorParams` giving the arm, the rotor
            constants and gravity.
        f_disturbance_W: ``(3,)`` external force on B, in W [N].

    Returns:
        ``(12,)`` ``[xyzDt, rpyDt, xyzDDt, rpyDDt]``.

    Raises:
        RuntimeError: from Drake's ``RollPitchYaw``, for a float or
            ``AutoDiffXd`` pitch within about 0.46 deg of gimbal lock.
    """
    T = scalar_type(state, u, physical, f_disturbance_W)
    if T is float:
        return float_quadrotor_time_derivatives(
            state, u, physical, params, f_disturbance_W
        )
    return _generic_time_derivatives(state, u, physical, params, f_disturbance_W, T)


def float_quadrotor_time_derivatives(state, u, physical, params, f_disturbance_W):
    """:func:`quadrotor_time_derivatives` for data known to be float (the
    plant's ``double`` system skips the scalar-type check): the scalar-Python
    :func:`_float_time_derivatives`, or the generic form near gimbal lock.

    Returns:
        ``(12,)`` float array.
    """
    if abs(math.cos(float(state[4]))) > _GIMBAL_LOCK_COS:
        return _float_time_derivatives(state, u, physical, params, f_disturbance_W)
    return _generic_time_derivatives(
        *(np.asarray(a, float) for a in (state, u, physical)),
        params,
        np.asarray(f_disturbance_W, float),
        float,
    )


def _float_time_derivatives(state, u, physical, params, f_disturbance_W):
    """:func:`quadrotor_time_derivatives` for float data, in scalar Python:
    ``R_WB`` of ``Rz(yaw) Ry(pitch) Rx(roll)``, the body rates
    ``w_B = E(roll, pitch) rpyDt`` and ``rpyDDt = E^-1 (alpha_B - Edot
    rpyDt)``, as Drake's ``RollPitchYaw`` maps."""
    (_, _, _, r, p, y, xd, yd, zd, rd, pd, ydt) = float_values(state)
    m, Ixx, Iyy, Izz, Ixy, Ixz, Iyz, dx, dy, dz = float_values(physical)
    u0, u1, u2, u3 = float_values(u)
    fx, fy, fz = float_values(f_disturbance_W)
    cr, sr = math.cos(r), math.sin(r)
    cp, sp = math.cos(p), math.sin(p)
    cy, sy = math.cos(y), math.sin(y)
    R00, R01, R02 = cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr
    R10, R11, R12 = sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr
    R20, R21, R22 = -sp, cp * sr, cp * cr
    kF, kM, L = params.force_constant, params.moment_constant, params.arm_length
    thrust = kF * (u0 + u1 + u2 + u3)
    tau = (L * kF * (u1 - u3), L * kF * (u2 - u0), kM * (u0 - u1 + u2 - u3))
    # Newton, with the drag in B: f_B = [0, 0, thrust] - D R_WB^T v_W.
    fb0 = -dx * (R00 * xd + R10 * yd + R20 * zd)
    fb1 = -dy * (R01 * xd + R11 * yd + R21 * zd)
    fb2 = thrust - dz * (R02 * xd + R12 * yd + R22 * zd)
    acc = (
        (R00 * fb0 + R01 * fb1 + R02 * fb2 + fx) / m,
        (R10 * fb0 + R11 * fb1 + R12 * fb2 + fy) / m,
        (R20 * fb0 + R21 * fb1 + R22 * fb2 + fz) / m - params.gravity,
    )
    # Euler: I alpha = tau - w x (I w).
    w = (rd - ydt * sp, pd * cr + ydt * sr * cp, -pd * sr + ydt * cr * cp)
    Iw = (
        Ixx * w[0] + Ixy * w[1] + Ixz * w[2],
        Ixy * w[0] + Iyy * w[1] + Iyz * w[2],
        Ixz * w[0] + Iyz * w[1] + Izz * w[2],
    )
    b = (
        tau[0] - (w[1] * Iw[2] - w[2] * Iw[1]),
        tau[1] - (w[2] * Iw[0] - w[0] * Iw[2]),
        tau[2] - (w[0] * Iw[1] - w[1] * Iw[0]),
    )
    a00, a01, a02 = Iyy * Izz - Iyz * Iyz, Ixz * Iyz - Ixy * Izz, Ixy * Iyz - Ixz * Iyy
    a11, a12 = Ixx * Izz - Ixz * Ixz, Ixy * Ixz - Ixx * Iyz
    a22 = Ixx * Iyy - Ixy * Ixy
    det = Ixx * a00 + Ixy * a01 + Ixz * a02
    alpha = (
        (a00 * b[0] + a01 * b[1] + a02 * b[2]) / det,
        (a01 * b[0] + a11 * b[1] + a12 * b[2]) / det,
        (a02 * b[0] + a12 * b[1] + a22 * b[2]) / det,
    )
    # rpyDDt = E^-1 (alpha - Edot rpyDt).
    c0 = alpha[0] + cp * pd * ydt
    c1 = alpha[1] + sr * rd * pd - (cr * cp * rd - sr * sp * pd) * ydt
    c2 = alpha[2] + cr * rd * pd + (sr * cp * rd + cr * sp * pd) * ydt
    pdd = cr * c1 - sr * c2
    ydd = (sr * c1 + cr * c2) / cp
    rdd = c0 + sp * ydd
    return np.array([xd, yd, zd, rd, pd, ydt, *acc, rdd, pdd, ydd])


def _generic_time_derivatives(state, u, physical, params, f_disturbance_W, T):
    """:func:`quadrotor_time_derivatives` for any scalar type ``T``."""
    p = _NamedEntries(PHYSICAL_PARAMETER_FIELDS, physical)
    rpy = RollPitchYaw_[T](state[3:6])
    rpyDt = state[9:12]
    v_WB_W = state[6:9]

    uF_Bz = params.force_constant * u
    uTau_Bz = params.moment_constant * u
    L = params.arm_length
    F_aero_B = np.array([0.0, 0.0, uF_Bz[0] + uF_Bz[1] + uF_Bz[2] + uF_Bz[3]])
    tau_B = np.array(
        [
            L * (uF_Bz[1] - uF_Bz[3]),
            L * (uF_Bz[2] - uF_Bz[0]),
            uTau_Bz[0] - uTau_Bz[1] + uTau_Bz[2] - uTau_Bz[3],
        ]
    )

    # Newton: m a = m g + R_WB (F_aero_B - D v_B) + F_disturbance_W.
    R_WB = rpy.ToRotationMatrix().matrix()
    v_WB_B = R_WB.T @ v_WB_W
    F_drag_B = -np.array([p.drag_x, p.drag_y, p.drag_z]) * v_WB_B
    F_gravity_W = np.array([0.0, 0.0, -p.mass * params.gravity])
    xyzDDt = (
        F_gravity_W + R_WB @ (F_aero_B + F_drag_B) + np.asarray(f_disturbance_W)
    ) / p.mass

    # Euler: I alpha + w x (I w) = tau, all in B.
    inertia = inertia_matrix(p)
    w_WB_B = rpy.CalcAngularVelocityInChildFromRpyDt(rpyDt)
    alpha_WB_B = _solve_symmetric_3x3(
        inertia, tau_B - np.cross(w_WB_B, inertia @ w_WB_B)
    )
    # The parent-frame map, as Drake's QuadrotorPlant: RollPitchYaw_'s
    # child-frame inverse maps cannot take a symbolic pitch.
    rpyDDt = rpy.CalcRpyDDtFromRpyDtAndAngularAccelInParent(rpyDt, R_WB @ alpha_WB_B)
    return np.concatenate([state[6:12], xyzDDt, rpyDDt])
