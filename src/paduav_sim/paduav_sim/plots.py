"""Figures of a run, equivalent to the paper's Figures 8-20, plus a one-page overview.

The table is a dict of column name -> (N,) array with the columns of ``trajectory.csv``
(:data:`paduav_sim.scenario.COLUMNS`, documented in ``docs/outputs.md``); :func:`read_table`
loads one from CSV, and a table built from a recorded bag has the same columns. The summary
(``summary.json`` content, optional) gives the actuator limits and masses (``plant``), the
requested duration and the divergence, which every figure marks. Matplotlib, Agg backend.

Reading aids: angles in degrees; actual solid, desired dashed, reference dotted; legends outside
the axes; saturated inputs shaded; a diverged run marked by a red line and the time it did not
fly greyed out. Attitude is also shown in hinge angles (:func:`hinge_angles`), which stay
regular at the vertical configuration where ZYX Euler angles are singular.
"""

import csv
import os

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.ticker import MultipleLocator  # noqa: E402
import numpy as np  # noqa: E402

from paduav_control.core import so3  # noqa: E402
from paduav_control.core.actuation import body_wrench  # noqa: E402
from paduav_control.core.params import VehicleParams  # noqa: E402

from .scenario import saturation_masks  # noqa: E402

DPI = 100
AXIS_COLORS = {'x': 'tab:red', 'y': 'tab:green', 'z': 'tab:blue'}
SUB_COLORS = {1: 'tab:orange', 2: 'tab:purple'}
EULER_SINGULAR_DEG = 85.0  # |ZYX pitch| above which the ZYX plot is shaded as near-singular


def read_table(path):
    """Read ``trajectory.csv`` into a dict of float arrays (one per column)."""
    with open(path, 'r', encoding='utf-8', newline='') as stream:
        reader = csv.reader(stream)
        header = next(reader)
        rows = np.array([[float(x) for x in row] for row in reader], dtype=float)
    if rows.size == 0:
        rows = np.zeros((0, len(header)))
    return {name: rows[:, i] for i, name in enumerate(header)}


def _quats(table, suffix=''):
    return np.stack([table['q' + c + suffix] for c in 'xyzw'], axis=1)


def _matrices(q):
    """Rotation matrices (N, 3, 3) of quaternions (N, 4) (x, y, z, w); NaN rows stay NaN."""
    out = np.full((len(q), 3, 3), np.nan)
    for i, x in enumerate(q):
        if np.all(np.isfinite(x)):
            out[i] = so3.quat_to_matrix(x)
    return out


def euler_angles(q):
    """ZYX Euler angles (N, 3) (roll, pitch, yaw) [rad] of quaternions (N, 4)."""
    out = np.full((len(q), 3), np.nan)
    for i, x in enumerate(q):
        if np.all(np.isfinite(x)):
            out[i] = so3.matrix_to_euler_zyx(so3.quat_to_matrix(x))
    return out


def hinge_angles(R):
    """Hinge angles (N, 3) ``(theta, phi, psi)`` [rad] of rotations (N, 3, 3), body to world.

    ``R = Rz(psi) Rx(phi) Ry(theta)``: ``psi`` is the heading of the hinge (body y) axis
    ``y_b = R e2`` (``psi = atan2(-y_b,x, y_b,y)``, the yaw when the body is not banked),
    ``phi = asin(y_b,z)`` its bank above the horizontal, and ``theta`` the pitch about it,
    the angle of the body x axis below the horizontal heading direction
    ``h = (cos psi, sin psi, 0)``: ``theta = atan2(h . R e3, h . R e1)``, in (-pi, pi];
    90 deg is the vertical configuration (body x down). The chart is singular only where the
    hinge axis is vertical (``|phi| = pi/2``), which the PADUAV never approaches, and regular
    through pitch 90 deg where ZYX Euler angles lose roll and yaw. For ``phi = 0`` it equals
    ZYX yaw and pitch wherever those are defined.
    """
    R = np.asarray(R, dtype=float).reshape(-1, 3, 3)
    y = R[:, :, 1]
    phi = np.arcsin(np.clip(y[:, 2], -1.0, 1.0))
    psi = np.arctan2(-y[:, 0], y[:, 1])
    h0, h1 = np.cos(psi), np.sin(psi)
    theta = np.arctan2(h0 * R[:, 0, 2] + h1 * R[:, 1, 2], h0 * R[:, 0, 0] + h1 * R[:, 1, 0])
    return np.stack([theta, phi, psi], axis=1)


def attitude_error_vectors(q, q_d):
    """``xi_e = log(R_d^T R)`` (N, 3) [rad] (principal branch); NaN where q_d is unknown."""
    out = np.full((len(q), 3), np.nan)
    for i, (a, b) in enumerate(zip(q, q_d)):
        if np.all(np.isfinite(a)) and np.all(np.isfinite(b)):
            out[i] = so3.log_so3(so3.quat_to_matrix(b).T @ so3.quat_to_matrix(a))
    return out


def actual_wrench(table, arm_length, mass_total, gravity):
    """Equivalent force (world, net of gravity) and torque (body) the rotors actually made.

    From the held commands ``T_i``, ``tau_i`` and the true joint angles and attitude: the
    body wrench of eq. 45 (:func:`paduav_control.core.actuation.body_wrench`, eq. 45 form
    without the joint torques), then ``F = R F_b - m_L g e3`` [N, world] and ``tau_b``
    [N m, body] (N, 3) each, comparable with the desired ``F_*`` and ``taub_*`` columns.
    """
    n = len(table['t'])
    force = np.full((n, 3), np.nan)
    torque = np.full((n, 3), np.nan)
    Rs = _matrices(_quats(table))
    for i in range(n):
        T = (table['T1'][i], table['T2'][i])
        beta = (table['beta1'][i], table['beta2'][i])
        tau = [[table[f'tau{k}_{c}'][i] for c in 'xyz'] for k in (1, 2)]
        if not (np.all(np.isfinite(T)) and np.all(np.isfinite(beta)) and
                np.all(np.isfinite(tau)) and np.all(np.isfinite(Rs[i]))):
            continue
        F_b, tau_b = body_wrench(T, beta, tau, arm_length)
        force[i] = Rs[i] @ F_b - np.array([0.0, 0.0, mass_total * gravity])
        torque[i] = tau_b
    return force, torque


# ------------------------------------------------------------------------- figure helpers
def _save(fig, out_dir, name, files):
    path = os.path.join(out_dir, name)
    fig.savefig(path, dpi=DPI, bbox_inches='tight')
    plt.close(fig)
    files.append(path)


def _note(fig, text, **kwargs):
    """A reading note under the axes of ``fig`` (laid out so that nothing overlaps)."""
    lines = text.count('\n') + 1
    fig.tight_layout(rect=(0.0, 0.025 * lines + 0.01, 1.0, 1.0))
    fig.text(0.01, 0.005, text, fontsize='small', va='bottom', **kwargs)


def _legend(ax, **kwargs):
    """Legend outside the axes, on the right, so that it never covers data."""
    ax.legend(loc='upper left', bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0,
              fontsize='small', **kwargs)


def _shade(ax, t, mask, color, label=None, alpha=0.18, rug=None):
    """Shade the time spans where ``mask`` holds (full axis height).

    ``rug``: also a tick at that height (axes fraction) for every such step, so that single
    steps, too thin to see as a span, still show.
    """
    if mask is None or not np.any(mask):
        return
    ax.fill_between(t, 0.0, 1.0, where=mask, transform=ax.get_xaxis_transform(),
                    color=color, alpha=alpha, linewidth=0.0, step='mid', label=label)
    if rug is not None:
        ax.plot(t[mask], np.full(int(np.count_nonzero(mask)), rug), '|', color=color, ms=7,
                transform=ax.get_xaxis_transform(), clip_on=False)


class _Run:
    """What every figure of one run needs: time, limits, duration and divergence."""

    def __init__(self, table, title, summary):
        summary = summary or {}
        self.summary = summary
        self.t = table['t']
        self.tag = f' ({title})' if title else ''
        plant = summary.get('plant') or {}
        v = VehicleParams()
        self.thrust_max = float(plant.get('thrust_max', v.thrust_max))
        self.torque_max = [float(x) for x in plant.get('torque_max', v.torque_max)]
        self.arm_length = float(plant.get('arm_length', v.arm_length))
        self.mass_total = float(plant.get('mass_total', v.mass_total))
        self.gravity = float(plant.get('gravity', v.gravity))
        self.diverged = bool(summary.get('diverged'))
        self.diverged_at = summary.get('diverged_at')
        self.reason = summary.get('divergence_reason') or ''
        end = float(self.t[-1]) if self.t.size else 0.0
        requested = summary.get('duration_requested')
        self.t_end = max(end, float(requested)) if requested else end

    def mark(self, axes, label_first=True):
        """Time limits, and on a diverged run the divergence line and the unflown time."""
        axes = np.atleast_1d(axes)
        for k, ax in enumerate(axes):
            ax.set_xlim(0.0, self.t_end)
            ax.grid(True, alpha=0.4)
            if not self.diverged or self.diverged_at is None:
                continue
            td = float(self.diverged_at)
            ax.axvline(td, color='red', lw=1.5)
            if self.t_end > td:
                ax.axvspan(td, self.t_end, color='0.88', zorder=0)
            if k == 0 and label_first:
                ax.text(0.5 * (td + self.t_end) if self.t_end > td else td, 0.5,
                        f'diverged at {td:.2f} s\n({self.reason}):\nrun stopped, no data',
                        transform=ax.get_xaxis_transform(), color='red', fontsize='small',
                        va='center', ha='center')

    def title(self, ax, text):
        ax.set_title(text + self.tag)


def _finish(run, fig, axes, title, out_dir, name, files, note=None, **note_kwargs):
    """Mark the run on every time axis, title the top one, label t, add the note, save."""
    axes = np.atleast_1d(axes)
    run.mark(axes)
    run.title(axes[0], title)
    axes[-1].set_xlabel('t [s]')
    if note:
        _note(fig, note, **note_kwargs)
    _save(fig, out_dir, name, files)


def _deg(x):
    return np.degrees(x)


def _signals(ax, t, actual, desired, reference=None, ylabel='', desired_label='desired '
             '(allocation)'):
    """Actual (solid), desired (dashed), optional reference (dotted) on one axis."""
    ax.plot(t, actual, label='actual')
    ax.plot(t, desired, '--', color='k', lw=1.0, label=desired_label)
    if reference is not None:
        ax.plot(t, reference, ':', color='tab:green', lw=2.0, label='reference')
    ax.set_ylabel(ylabel)
    _legend(ax)


def _ref_deg(table, key):
    return _deg(table[key]) if key in table else None


def _unwrap_deg(x):
    """Radians (N,) -> degrees, unwrapped across NaN gaps (no 360 deg jumps)."""
    out = np.full(len(x), np.nan)
    fin = np.isfinite(x)
    if np.any(fin):
        out[fin] = np.degrees(np.unwrap(x[fin]))
    return out


def _hinge_deg(q):
    ang = hinge_angles(_matrices(q))
    return _unwrap_deg(ang[:, 0]), _deg(ang[:, 1]), _unwrap_deg(ang[:, 2])


# ------------------------------------------------------------------------- figures
def plot_position(run, table, out_dir, files):
    """``position.png`` (Figs. 8, 17): p and p_d per world axis, and |p - p_d|."""
    t = run.t
    fig, axes = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    for ax, c in zip(axes, 'xyz'):
        ax.plot(t, table['p' + c], color=AXIS_COLORS[c], label=f'p_{c} actual')
        ax.plot(t, table['p' + c + '_d'], '--', color='k', lw=1.0, label=f'p_{c},d desired')
        ax.set_ylabel(f'{c} [m]')
        _legend(ax)
    axes[3].plot(t, table['pos_err'], color='k', label='|p - p_d|')
    axes[3].set_ylabel('error [m]')
    _legend(axes[3])
    _finish(run, fig, axes, 'Position of the body centre, world ENU', out_dir, 'position.png',
            files)


def plot_attitude(run, table, out_dir, files):
    """``attitude.png``: hinge angles (regular at the vertical) and the body-x error."""
    t = run.t
    th, ph, ps = _hinge_deg(_quats(table))
    th_d, ph_d, ps_d = _hinge_deg(_quats(table, '_d'))
    fig, axes = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    _signals(axes[0], t, th, th_d, _ref_deg(table, 'theta_ref'), 'pitch theta [deg]')
    axes[0].yaxis.set_major_locator(MultipleLocator(90.0 if np.nanmax(np.abs(th)) > 95 else 30.0))
    _signals(axes[1], t, ps, ps_d, _ref_deg(table, 'psi_ref'), 'heading psi [deg]')
    _signals(axes[2], t, ph, ph_d, None, 'bank phi [deg]')
    axes[3].plot(t, _deg(table['x_axis_err']), color='tab:red',
                 label='body x axis vs reference')
    axes[3].set_ylabel('x-axis error [deg]')
    _legend(axes[3])
    _finish(run, fig, axes, 'Attitude in hinge angles: R = Rz(psi) Rx(phi) Ry(theta)',
            out_dir, 'attitude.png', files,
            note='theta: pitch about the hinge (body y) axis, the angle of the body x '
             'axis below the horizontal; 90 deg = vertical configuration (body x down).\n'
             'psi: heading of the hinge axis; phi: its bank. Regular at the vertical (singular '
             'only if the hinge axis were vertical, |phi| = 90 deg), unlike ZYX Euler angles.')


def plot_euler(run, table, out_dir, files):
    """``attitude_euler.png`` (Fig. 9): ZYX Euler angles in degrees, singular band shaded."""
    t = run.t
    eul = _deg(euler_angles(_quats(table)))
    eul_d = _deg(euler_angles(_quats(table, '_d')))
    with np.errstate(invalid='ignore'):
        near = (np.abs(eul[:, 1]) > EULER_SINGULAR_DEG) | \
            (np.abs(eul_d[:, 1]) > EULER_SINGULAR_DEG)
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for i, (ax, name) in enumerate(zip(axes, ('roll', 'pitch', 'yaw'))):
        _shade(ax, t, near, 'gold', alpha=0.35,
               label=f'|pitch| > {EULER_SINGULAR_DEG:g} deg: ZYX near-singular')
        ref = {'pitch': 'theta_ref', 'yaw': 'psi_ref'}.get(name)
        _signals(ax, t, eul[:, i], eul_d[:, i], _ref_deg(table, ref) if ref else None,
                 f'{name} [deg]')
    _finish(run, fig, axes, 'Attitude, ZYX Euler angles R = Rz(yaw) Ry(pitch) Rx(roll)',
            out_dir, 'attitude_euler.png', files,
            note='ZYX Euler angles are singular at pitch = +-90 deg (gimbal lock, '
             'shaded): there roll and yaw are not defined, only their sum or difference,\n'
             'so both may jump by 180 deg while the vehicle moves smoothly. That is the '
             'representation, not the vehicle: see attitude.png (hinge angles).',
             color='darkgoldenrod')


def plot_attitude_error(run, table, out_dir, files):
    """``attitude_error.png`` (Figs. 10, 19): xi_e = log(R_d^T R) and |xi_e| in degrees."""
    t = run.t
    xi = _deg(attitude_error_vectors(_quats(table), _quats(table, '_d')))
    fig, ax = plt.subplots(figsize=(9, 4.2))
    for i, c in enumerate('xyz'):
        ax.plot(t, xi[:, i], color=AXIS_COLORS[c], lw=1.0, label=f'xi_e,{c} (body)')
    ax.plot(t, np.linalg.norm(xi, axis=1), 'k', lw=1.2, label='|xi_e| (geodesic)')
    ax.set_ylabel('[deg]')
    _legend(ax)
    _finish(run, fig, ax, 'Attitude error xi_e = log(R_d^T R) (R_d from the allocation)',
            out_dir, 'attitude_error.png', files)


def plot_quaternion(run, table, out_dir, files):
    """``attitude_quaternion.png`` (Figs. 11, 18): q and q_d, (x, y, z, w) body to world."""
    t = run.t
    q, q_d = _quats(table), _quats(table, '_d')
    fig, axes = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    for i, (ax, c) in enumerate(zip(axes, 'xyzw')):
        ax.plot(t, q[:, i], label=f'q_{c} actual')
        ax.plot(t, q_d[:, i], '--', color='k', lw=1.0, label=f'q_{c},d desired')
        ax.set_ylabel(f'q_{c}')
        _legend(ax)
    _finish(run, fig, axes, 'Attitude quaternion (x, y, z, w), body to world', out_dir,
            'attitude_quaternion.png', files)


def _pct(mask):
    return 100.0 * float(np.count_nonzero(mask)) / max(1, len(mask))


def _thrust_panel(run, table, ax, sat):
    t = run.t
    for k in (1, 2):
        m = sat[f'T{k}']
        _shade(ax, t, m, SUB_COLORS[k], label=f'T_{k} at a limit ({_pct(m):.1f} % of steps)',
               rug=1.0 - 0.04 * k)
        ax.plot(t, table[f'T{k}'], color=SUB_COLORS[k], label=f'T_{k}')
    for y in (0.0, run.thrust_max):
        ax.axhline(y, color='0.3', ls='--', lw=0.8)
    ax.plot([], [], color='0.3', ls='--', lw=0.8, label=f'limits 0, {run.thrust_max:g} N')
    ax.set_ylabel('thrust [N]')
    _legend(ax)


def plot_inputs(run, table, out_dir, files):
    """``inputs.png`` (Fig. 12): thrust and torque of each quadrotor, limits and saturation."""
    t = run.t
    sat = saturation_masks(table, run.thrust_max, run.torque_max)
    fig, axes = plt.subplots(3, 1, figsize=(9, 9), sharex=True)
    _thrust_panel(run, table, axes[0], sat)
    for k, ax in ((1, axes[1]), (2, axes[2])):
        for j, c in enumerate('xyz'):
            m = sat[f'tau{k}_{c}']
            _shade(ax, t, m, AXIS_COLORS[c], rug=1.0 - 0.04 * (j + 1))
            ax.plot(t, table[f'tau{k}_{c}'], color=AXIS_COLORS[c], lw=0.8,
                    label=f'tau_{k}{c}: limit +-{run.torque_max[j]:g}, '
                    f'at it {_pct(m):.1f} %')
            if j == 1 or run.torque_max[j] != run.torque_max[1]:
                for s in (-1.0, 1.0):
                    ax.axhline(s * run.torque_max[j], color=AXIS_COLORS[c], ls='--', lw=0.8)
        ax.set_ylabel(f'torque {k} [N m]')
        _legend(ax, title='shaded and ticked: at the limit')
    _finish(run, fig, axes, 'Control inputs of each quadrotor (torques in the subplane frames)',
            out_dir, 'inputs.png', files)


def plot_wrench(run, table, out_dir, files):
    """``equivalent_force.png`` (Fig. 13), ``equivalent_torque.png`` (Fig. 14)."""
    t = run.t
    force, torque = actual_wrench(table, run.arm_length, run.mass_total, run.gravity)
    for name, key, unit, actual, what in (
            ('equivalent_force.png', 'F', 'N', force,
             'Equivalent force, world, net of gravity: F_ext,d desired vs made by the rotors'),
            ('equivalent_torque.png', 'taub', 'N m', torque,
             'Equivalent torque on the body, body frame: tau_b,d desired vs made (eq. 45)')):
        if key + '_x' not in table:
            continue
        fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        for ax, (i, c) in zip(axes, enumerate('xyz')):
            ax.plot(t, table[f'{key}_{c}'], '--', color='k', lw=0.8,
                    label=f'{key}_{c} desired')
            ax.plot(t, actual[:, i], color=AXIS_COLORS[c], lw=1.0, label=f'{key}_{c} actual')
            ax.set_ylabel(f'{c} [{unit}]')
            _legend(ax)
        _finish(run, fig, axes, what, out_dir, name, files,
                note='actual: eq. 45 from the held thrusts and torques, the true joint '
                 'angles and attitude' + (' (F = R F_b - m_L g e3)' if key == 'F' else ''))


def plot_joints(run, table, out_dir, files):
    """``joints.png`` (Figs. 15, 20): beta_i and beta_i,d in degrees, and their error."""
    t = run.t
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    for k, ax in ((1, axes[0]), (2, axes[1])):
        ax.plot(t, _deg(table[f'beta{k}']), color=SUB_COLORS[k], label=f'beta_{k} actual')
        ax.plot(t, _deg(table[f'beta{k}_d']), '--', color='k', lw=1.0,
                label=f'beta_{k},d desired')
        ax.set_ylabel(f'beta_{k} [deg]')
    for k in (1, 2):
        axes[2].plot(t, _deg(table[f'beta{k}'] - table[f'beta{k}_d']), color=SUB_COLORS[k],
                     lw=1.0, label=f'beta_{k} - beta_{k},d')
    axes[2].set_ylabel('error [deg]')
    for ax in axes:
        _legend(ax)
    _finish(run, fig, axes, 'Joint angles (rotation of each quadrotor about body +y)', out_dir,
            'joints.png', files)


def _equal_limits(pts, pad=0.05, floor=0.1):
    """Per-axis (lo, hi) with one common scale: the largest span plus a margin."""
    lo, hi = np.nanmin(pts, axis=0), np.nanmax(pts, axis=0)
    span = max(float(np.max(hi - lo)), floor) * (1.0 + 2.0 * pad)
    mid = 0.5 * (lo + hi)
    return [(m - 0.5 * span, m + 0.5 * span) for m in mid]


def _path_points(table):
    p = np.stack([table['px'], table['py'], table['pz']], axis=1)
    p_d = np.stack([table['px_d'], table['py_d'], table['pz_d']], axis=1)
    both = np.concatenate([p, p_d])
    return p, p_d, both[np.all(np.isfinite(both), axis=1)]


def _top_view(run, ax, p, p_d, pts):
    ax.plot(p_d[:, 0], p_d[:, 1], '--', color='k', lw=1.0, label='desired')
    ax.plot(p[:, 0], p[:, 1], color='tab:blue', lw=1.0, label='actual')
    ax.plot(p[0, 0], p[0, 1], 'o', color='tab:green', label='start')
    ax.plot(p[-1, 0], p[-1, 1], 's', color='red' if run.diverged else 'k',
            label='divergence' if run.diverged else 'end')
    (x0, x1), (y0, y1), _ = _equal_limits(pts)
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect('equal', adjustable='box')
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.grid(True, alpha=0.4)


def plot_path(run, table, out_dir, files):
    """``path_3d.png`` (Fig. 16): the path in 3-D and from above, equal scales on every axis."""
    p, p_d, pts = _path_points(table)
    if not pts.size:
        return
    fig = plt.figure(figsize=(13, 5.5))
    fig.subplots_adjust(wspace=0.35)
    ax = fig.add_subplot(1, 2, 1, projection='3d')
    ax.plot(p_d[:, 0], p_d[:, 1], p_d[:, 2], '--', color='k', lw=1.0, label='desired')
    ax.plot(p[:, 0], p[:, 1], p[:, 2], color='tab:blue', lw=1.0, label='actual')
    ax.scatter(*p[0], color='tab:green', label='start')
    ax.scatter(*p[-1], color='red' if run.diverged else 'k', marker='s',
               label='divergence' if run.diverged else 'end')
    lims = _equal_limits(pts)
    ax.set_xlim(*lims[0])
    ax.set_ylim(*lims[1])
    ax.set_zlim(*lims[2])
    ax.set_box_aspect((1.0, 1.0, 1.0))   # equal ranges in a cube: a circle looks round
    ax.set_xlabel('x [m]')
    ax.set_ylabel('y [m]')
    ax.set_zlabel('z [m]')
    ax.set_title('3-D, world ENU, equal scales')
    top = fig.add_subplot(1, 2, 2)
    _top_view(run, top, p, p_d, pts)
    top.set_title('seen from above (x-y), equal scales')
    _legend(top)
    text = 'Path of the body centre' + run.tag
    if run.diverged:
        text += f': diverged at {float(run.diverged_at):.2f} s'
    fig.suptitle(text)
    _save(fig, out_dir, 'path_3d.png', files)


def plot_overview(run, table, out_dir, files):
    """``overview.png``: one page of the key signals of the run, with its summary numbers."""
    t = run.t
    s = run.summary
    fig, axes = plt.subplots(3, 2, figsize=(14, 10), sharex=True)
    th, _, _ = _hinge_deg(_quats(table))
    th_d, _, _ = _hinge_deg(_quats(table, '_d'))
    ax = axes[0, 0]
    _signals(ax, t, th, th_d, _ref_deg(table, 'theta_ref'), 'pitch about hinge [deg]',
             'desired')
    ax.set_title('Body pitch (90 deg = vertical, body x down)')
    ax = axes[0, 1]
    ax.plot(t, _deg(table['x_axis_err']), color='tab:red', label='body x axis vs reference')
    ax.plot(t, _deg(table['att_err']), color='k', lw=1.0, label='|xi_e| vs allocation R_d')
    ax.set_ylabel('attitude error [deg]')
    ax.set_title('Attitude errors')
    _legend(ax)
    ax = axes[1, 0]
    for c in 'xyz':
        ax.plot(t, table['p' + c] - table['p' + c + '_d'], color=AXIS_COLORS[c], lw=1.0,
                label=f'p_{c} - p_{c},d')
    ax.plot(t, table['pos_err'], color='k', lw=1.2, label='|p - p_d|')
    ax.set_ylabel('position error [m]')
    ax.set_title('Position error (world ENU)')
    _legend(ax)
    ax = axes[1, 1]
    for k in (1, 2):
        ax.plot(t, _deg(table[f'beta{k}']), color=SUB_COLORS[k], label=f'beta_{k}')
        ax.plot(t, _deg(table[f'beta{k}_d']), '--', color='k', lw=0.8,
                label='desired' if k == 1 else None)
    ax.set_ylabel('joint angle [deg]')
    ax.set_title('Joint angles')
    _legend(ax)
    sat = saturation_masks(table, run.thrust_max, run.torque_max)
    _thrust_panel(run, table, axes[2, 0], sat)
    axes[2, 0].set_title('Thrusts (shaded: at a limit)')
    ax = axes[2, 1]
    for k in (1, 2):
        for c in 'xyz':
            m = sat[f'tau{k}_{c}']
            if np.any(m):
                _shade(ax, t, m, AXIS_COLORS[c], alpha=0.12)
        mag = np.max(np.abs(np.stack([table[f'tau{k}_{c}'] / lim for c, lim in
                                      zip('xyz', run.torque_max)])), axis=0)
        ax.plot(t, 100.0 * mag, color=SUB_COLORS[k], lw=1.0,
                label=f'subplane {k}, max over axes')
    ax.axhline(100.0, color='0.3', ls='--', lw=0.8)
    ax.set_ylim(0.0, 110.0)
    ax.set_ylabel('|tau_i| / limit [%]')
    ax.set_title('Torque use (shaded: an axis at its limit)')
    _legend(ax)
    run.mark(axes[0])
    for row in axes[1:]:
        run.mark(row, label_first=False)
    for ax in axes[-1]:
        ax.set_xlabel('t [s]')

    def num(key, fmt):
        v = s.get(key)
        return format(v, fmt) if isinstance(v, (int, float)) else '-'

    head = f'Overview{run.tag}'
    if run.diverged:
        head += f': DIVERGED at {float(run.diverged_at):.2f} s ({run.reason})'
    sub = (f'RMS / max position error {num("rms_position_error", ".3f")} / '
           f'{num("max_position_error", ".3f")} m, final body-x error '
           f'{num("final_x_axis_error_deg", ".2f")} deg, thrust '
           f'{num("min_thrust", ".1f")}-{num("max_thrust", ".1f")} N')
    fig.suptitle(head + '\n' + sub)
    fig.tight_layout()
    _save(fig, out_dir, 'overview.png', files)


FIGURES = (plot_overview, plot_position, plot_attitude, plot_euler, plot_attitude_error,
           plot_quaternion, plot_inputs, plot_wrench, plot_joints, plot_path)


def plot_all(table, out_dir, title='', summary=None):
    """Write every figure into ``out_dir``; returns the list of PNG paths.

    Files: ``overview.png`` (dashboard of the key signals), ``position.png`` (Figs. 8, 17),
    ``attitude.png`` (hinge angles, regular at the vertical), ``attitude_euler.png`` (Fig. 9),
    ``attitude_error.png`` (Figs. 10, 19), ``attitude_quaternion.png`` (Figs. 11, 18),
    ``inputs.png`` (Fig. 12), ``equivalent_force.png`` (Fig. 13),
    ``equivalent_torque.png`` (Fig. 14), ``joints.png`` (Figs. 15, 20), ``path_3d.png``
    (Fig. 16).

    Parameters
    ----------
    table : dict column -> (N,) array (``trajectory.csv``)
    out_dir : str
    title : str, appended to each figure's title
    summary : dict or None, ``summary.json`` content (limits, duration, divergence)
    """
    os.makedirs(out_dir, exist_ok=True)
    files = []
    if table['t'].size == 0:
        return files
    run = _Run(table, title, summary)
    with np.errstate(invalid='ignore'):
        for figure in FIGURES:
            figure(run, table, out_dir, files)
    return files


def main(argv=None):
    """Re-plot a run directory: ``python -m paduav_sim.plots DIR`` (trajectory.csv, summary)."""
    import argparse
    import json
    ap = argparse.ArgumentParser(description='Write the figures of a run directory again.')
    ap.add_argument('run_dir')
    args = ap.parse_args(argv)
    table = read_table(os.path.join(args.run_dir, 'trajectory.csv'))
    summary = None
    path = os.path.join(args.run_dir, 'summary.json')
    if os.path.isfile(path):
        with open(path, 'r', encoding='utf-8') as stream:
            summary = json.load(stream)
    title = ''
    if summary:
        title = f"{summary.get('scenario')}, {summary.get('controller')}"
    for f in plot_all(table, args.run_dir, title, summary):
        print(f)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
