"""SO(3) toolkit: hat/vee, exponential coordinates, dexp, quaternions, Euler ZYX (eqs. 20-23).

Two layers:

* the public functions (``hat``, ``exp_so3``, ...) take and return ``numpy`` arrays;
* the private ``_*`` helpers work on plain Python floats: 3-vectors are tuples, 3x3 matrices are
  flat row-major 9-tuples ``(r00, r01, r02, r10, ..., r22)``. The control core's algorithms are
  written with them (``R_e = _mtm(R_d, R)``, ``_log(R_e)``, ...), because for fixed-size 3x3
  math a numpy call costs about 1 us of overhead and a SciPy ``Rotation`` construction about
  10-20 us, which would not fit the 50 us control step (measured figures in
  ``docs/conventions.md``). Each public function is its helper plus the array conversion, so
  there is one implementation of each formula. SciPy ``Rotation`` is used as the independent
  reference in the tests (quaternion and Euler conversions are cross-checked against it).

Conventions (docs/conventions.md): ``R`` maps body to world; quaternions are (x, y, z, w),
Hamilton; ``exp(hat(xi))`` by Rodrigues (eq. 20); right-trivialised derivative
``d/dt exp(hat(xi)) = exp(hat(xi)) hat(dexp(xi) xi_dot)`` (eq. 21) with
``dexp(xi) = I - (1 - cos t)/t^2 hat(xi) + (t - sin t)/t^3 hat(xi)^2``, ``t = |xi|`` (eq. 22)
and ``xi_dot = dexp_inv(xi) omega`` (eq. 23).
"""

import math

import numpy as np

PI = math.pi
TWO_PI = 2.0 * math.pi
_I9 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


# --------------------------------------------------------------------------------------------
# scalar helpers (hot path)
# --------------------------------------------------------------------------------------------

def wrap_pi(a):
    """Wrap an angle [rad] to [-pi, pi)."""
    return (a + PI) % TWO_PI - PI


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


def _dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _norm(a):
    return math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])


def _mm(a, b):
    """Product of two flat row-major 3x3 matrices."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = a
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = b
    return (a0 * b0 + a1 * b3 + a2 * b6, a0 * b1 + a1 * b4 + a2 * b7, a0 * b2 + a1 * b5 + a2 * b8,
            a3 * b0 + a4 * b3 + a5 * b6, a3 * b1 + a4 * b4 + a5 * b7, a3 * b2 + a4 * b5 + a5 * b8,
            a6 * b0 + a7 * b3 + a8 * b6, a6 * b1 + a7 * b4 + a8 * b7, a6 * b2 + a7 * b5 + a8 * b8)


def _mtm(a, b):
    """``a^T b`` for flat row-major 3x3 matrices."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = a
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = b
    return (a0 * b0 + a3 * b3 + a6 * b6, a0 * b1 + a3 * b4 + a6 * b7, a0 * b2 + a3 * b5 + a6 * b8,
            a1 * b0 + a4 * b3 + a7 * b6, a1 * b1 + a4 * b4 + a7 * b7, a1 * b2 + a4 * b5 + a7 * b8,
            a2 * b0 + a5 * b3 + a8 * b6, a2 * b1 + a5 * b4 + a8 * b7, a2 * b2 + a5 * b5 + a8 * b8)


def _mv(a, v):
    """``a v`` for a flat 3x3 matrix and a 3-vector."""
    x, y, z = v
    return (a[0] * x + a[1] * y + a[2] * z,
            a[3] * x + a[4] * y + a[5] * z,
            a[6] * x + a[7] * y + a[8] * z)


def _mtv(a, v):
    """``a^T v`` for a flat 3x3 matrix and a 3-vector."""
    x, y, z = v
    return (a[0] * x + a[3] * y + a[6] * z,
            a[1] * x + a[4] * y + a[7] * z,
            a[2] * x + a[5] * y + a[8] * z)


def _ry(a):
    c = math.cos(a)
    s = math.sin(a)
    return (c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)


def _rz(a):
    c = math.cos(a)
    s = math.sin(a)
    return (c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)


def _exp(xi):
    """Rodrigues' formula (eq. 20) on a 3-tuple, as a flat 9-tuple; series below |xi| = 1e-6.

    ``exp(hat(xi)) = I + a hat(xi) + b hat(xi)^2``, ``a = sin t / t``, ``b = (1 - cos t)/t^2``,
    ``t = |xi|``. The simulator's integrator and its compiled kernel (``paduav_sim._physics``,
    the same arithmetic in the same order) use it too.
    """
    tx, ty, tz = xi
    t2 = tx * tx + ty * ty + tz * tz
    if t2 < 1e-12:
        a = 1.0 - t2 / 6.0
        b = 0.5 - t2 / 24.0
    else:
        t = math.sqrt(t2)
        a = math.sin(t) / t
        b = (1.0 - math.cos(t)) / t2
    return (1.0 - b * (ty * ty + tz * tz), -a * tz + b * tx * ty, a * ty + b * tx * tz,
            a * tz + b * tx * ty, 1.0 - b * (tx * tx + tz * tz), -a * tx + b * ty * tz,
            -a * ty + b * tx * tz, a * tx + b * ty * tz, 1.0 - b * (tx * tx + ty * ty))


def _log(r):
    """Principal exponential coordinates ``xi``, ``|xi| <= pi``, of a flat rotation matrix.

    The angle is ``atan2(|vee(R - R^T)|/2, (tr R - 1)/2)`` (accurate at every angle). Away from
    pi the axis comes from the skew part; within cos(t) < -0.99 it comes from the symmetric part
    ``(R + R^T)/2 = cos t I + (1 - cos t) n n^T`` with the sign fixed by the skew part, which
    stays accurate at pi where the skew part vanishes.
    """
    r0, r1, r2, r3, r4, r5, r6, r7, r8 = r
    wx = 0.5 * (r7 - r5)
    wy = 0.5 * (r2 - r6)
    wz = 0.5 * (r3 - r1)
    s = math.sqrt(wx * wx + wy * wy + wz * wz)
    c = 0.5 * (r0 + r4 + r8 - 1.0)
    t = math.atan2(s, c)
    if c > -0.99:
        k = 1.0 + s * s / 6.0 if s < 1e-6 else t / s
        return (k * wx, k * wy, k * wz)
    omc = 1.0 - c
    d0 = (r0 - c) / omc
    d1 = (r4 - c) / omc
    d2 = (r8 - c) / omc
    if d0 >= d1 and d0 >= d2:
        n0 = math.sqrt(max(d0, 0.0))
        n1 = 0.5 * (r1 + r3) / omc / n0
        n2 = 0.5 * (r2 + r6) / omc / n0
    elif d1 >= d2:
        n1 = math.sqrt(max(d1, 0.0))
        n0 = 0.5 * (r1 + r3) / omc / n1
        n2 = 0.5 * (r5 + r7) / omc / n1
    else:
        n2 = math.sqrt(max(d2, 0.0))
        n0 = 0.5 * (r2 + r6) / omc / n2
        n1 = 0.5 * (r5 + r7) / omc / n2
    inv = 1.0 / math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    if n0 * wx + n1 * wy + n2 * wz < 0.0:
        inv = -inv
    return (t * n0 * inv, t * n1 * inv, t * n2 * inv)


def _quat_to_mat(q):
    """Flat rotation matrix of a quaternion (x, y, z, w); normalises, sign-invariant."""
    x, y, z, w = q
    n = x * x + y * y + z * z + w * w
    s = 2.0 / n
    xx, yy, zz = s * x * x, s * y * y, s * z * z
    xy, xz, yz = s * x * y, s * x * z, s * y * z
    wx, wy, wz = s * w * x, s * w * y, s * w * z
    return (1.0 - yy - zz, xy - wz, xz + wy,
            xy + wz, 1.0 - xx - zz, yz - wx,
            xz - wy, yz + wx, 1.0 - xx - yy)


def _mat_to_quat(r):
    """Quaternion (x, y, z, w), w >= 0, of a flat rotation matrix (Shepperd's method)."""
    r0, r1, r2, r3, r4, r5, r6, r7, r8 = r
    tr = r0 + r4 + r8
    if tr >= r0 and tr >= r4 and tr >= r8:
        w = 0.5 * math.sqrt(max(1.0 + tr, 0.0))
        f = 0.25 / w
        q = ((r7 - r5) * f, (r2 - r6) * f, (r3 - r1) * f, w)
    elif r0 >= r4 and r0 >= r8:
        x = 0.5 * math.sqrt(max(1.0 + r0 - r4 - r8, 0.0))
        f = 0.25 / x
        q = (x, (r1 + r3) * f, (r2 + r6) * f, (r7 - r5) * f)
    elif r4 >= r8:
        y = 0.5 * math.sqrt(max(1.0 - r0 + r4 - r8, 0.0))
        f = 0.25 / y
        q = ((r1 + r3) * f, y, (r5 + r7) * f, (r2 - r6) * f)
    else:
        z = 0.5 * math.sqrt(max(1.0 - r0 - r4 + r8, 0.0))
        f = 0.25 / z
        q = ((r2 + r6) * f, (r5 + r7) * f, z, (r3 - r1) * f)
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    if q[3] < 0.0:
        n = -n
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def _flat(R):
    """Flat 9-tuple of a (3,3) array-like."""
    a = np.asarray(R, dtype=float).reshape(9)
    return tuple(a.tolist())


def _arr(m9):
    return np.array(m9, dtype=float).reshape(3, 3)


# --------------------------------------------------------------------------------------------
# public numpy API
# --------------------------------------------------------------------------------------------

def hat(w):
    """Skew matrix ``hat(w)`` with ``hat(w) v = w x v``; w (3,) -> (3,3)."""
    x, y, z = (float(c) for c in w)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def vee(W):
    """Inverse of :func:`hat` (of the skew part): (3,3) -> (3,)."""
    W = np.asarray(W, dtype=float)
    return 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])


def exp_so3(xi):
    """Rotation ``exp(hat(xi))`` (Rodrigues, eq. 20); xi (3,) [rad] -> (3,3)."""
    return _arr(_exp(tuple(float(c) for c in xi)))


def log_so3(R):
    """Principal exponential coordinates of ``R`` (3,3) -> xi (3,), ``|xi| <= pi`` [rad].

    Robust near 0 (series) and near pi (symmetric-part axis); at exactly pi either of the two
    antipodal representatives may be returned.
    """
    return np.array(_log(_flat(R)))


def _coeffs_dexp(t2):
    if t2 < 1e-8:
        return 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0
    t = math.sqrt(t2)
    return (1.0 - math.cos(t)) / t2, (t - math.sin(t)) / (t2 * t)


def dexp(xi):
    """Right-trivialised differential of exp (eq. 22): ``I - b hat(xi) + c hat(xi)^2``.

    ``b = (1 - cos t)/t^2``, ``c = (t - sin t)/t^3``, ``t = |xi|``. xi (3,) -> (3,3).
    """
    xi = np.asarray(xi, dtype=float)
    b, c = _coeffs_dexp(float(xi @ xi))
    H = hat(xi)
    return np.eye(3) - b * H + c * (H @ H)


def dexp_inv(xi):
    """Inverse of :func:`dexp`, ``J_a(xi)`` of eq. 23: ``I + hat/2 + d hat^2``.

    ``d = 1/t^2 - cot(t/2)/(2 t)``; finite for ``|xi| < 2 pi``. xi (3,) -> (3,3).
    """
    xi = np.asarray(xi, dtype=float)
    t2 = float(xi @ xi)
    if t2 < 1e-8:
        d = 1.0 / 12.0 + t2 / 720.0
    else:
        t = math.sqrt(t2)
        d = 1.0 / t2 - math.cos(0.5 * t) / (2.0 * t * math.sin(0.5 * t))
    H = hat(xi)
    return np.eye(3) + 0.5 * H + d * (H @ H)


def quat_to_matrix_flat(q):
    """Row-major 9-tuple rotation matrix of a quaternion (x, y, z, w); normalised first."""
    return _quat_to_mat(q)


def matrix_flat_to_quat(r):
    """Quaternion 4-tuple (x, y, z, w), ``w >= 0``, of a row-major 9-sequence rotation."""
    return _mat_to_quat(r)


def quat_to_matrix(q):
    """Rotation matrix (3,3) of a quaternion (x, y, z, w) (normalised first; q and -q agree)."""
    return _arr(_quat_to_mat(tuple(float(c) for c in q)))


def matrix_to_quat(R):
    """Quaternion (4,) (x, y, z, w) of a rotation matrix, canonical sign ``w >= 0``."""
    return np.array(_mat_to_quat(_flat(R)))


def Rx(a):
    """Rotation (3,3) about x by ``a`` [rad]."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def Ry(a):
    """Rotation (3,3) about y by ``a`` [rad]; ``Ry(pi/2) e1 = -e3``."""
    return _arr(_ry(float(a)))


def Rz(a):
    """Rotation (3,3) about z by ``a`` [rad]."""
    return _arr(_rz(float(a)))


def euler_zyx_to_matrix(phi, theta, psi):
    """``Rz(psi) Ry(theta) Rx(phi)`` (3,3): roll phi, pitch theta, yaw psi [rad]."""
    return Rz(psi) @ Ry(theta) @ Rx(phi)


def matrix_to_euler_zyx(R):
    """ZYX angles ``(phi, theta, psi)`` [rad] of ``R``; theta in [-pi/2, pi/2].

    At gimbal lock (``|cos theta| < 1e-9``) roll is set to 0 and the remaining angle goes to
    yaw, so ``euler_zyx_to_matrix(*matrix_to_euler_zyx(R)) == R`` still holds.
    """
    R = np.asarray(R, dtype=float)
    s = -R[2, 0]
    theta = math.asin(max(-1.0, min(1.0, s)))
    if math.hypot(R[2, 1], R[2, 2]) < 1e-9:
        phi = 0.0
        psi = math.atan2(-R[0, 1], R[1, 1])
    else:
        phi = math.atan2(R[2, 1], R[2, 2])
        psi = math.atan2(R[1, 0], R[0, 0])
    return phi, theta, psi


def quat_geodesic_error(qa, qb):
    """:func:`geodesic_error` of two quaternions (x, y, z, w) [rad], on floats (no arrays).

    Equal, bit for bit, to ``geodesic_error(quat_to_matrix(qa), quat_to_matrix(qb))``.
    """
    return _geodesic(_quat_to_mat(tuple(float(c) for c in qa)),
                     _quat_to_mat(tuple(float(c) for c in qb)))


def _geodesic(ra, rb):
    r = _mtm(ra, rb)
    s = 0.5 * math.sqrt((r[7] - r[5]) ** 2 + (r[2] - r[6]) ** 2 + (r[3] - r[1]) ** 2)
    return math.atan2(s, 0.5 * (r[0] + r[4] + r[8] - 1.0))


def geodesic_error(Ra, Rb):
    """Geodesic distance ``|log(Ra^T Rb)|`` in [0, pi] [rad] between two rotations (3,3)."""
    return _geodesic(_flat(Ra), _flat(Rb))
