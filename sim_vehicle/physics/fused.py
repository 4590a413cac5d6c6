"""The fused control step: :func:`control_steps`, integrator.rk4_step written out on floats and compiled.

A fast path kept beside its readable twin (integrator.rk4_step) because it pays: see
bench/bench_physics.py (µs per substep both ways and the ratio, in one process). Used by
integrator.step_control_list for a vehicle without the realism effects; tests hold it equal to
the readable path bit for bit (tests/test_sim_fastpath.py, tests/test_sim_physics.py).

The loop is compiled with numba (``@njit(cache=True)``, no fastmath: IEEE arithmetic in the same
operation order as the readable twin, so the numbers are the same bits). The compiled code is cached
beside this file (``__pycache__``, or NUMBA_CACHE_DIR): the first process after an install compiles it
(2-4 s on this machine; `make install` does it, sweeplab/warm_jit.py), every later process loads it.
"""

from __future__ import annotations

import math

from numba import njit

from sim_vehicle.physics.rig import _MIN_COS2_PITCH, singular_error
from sim_vehicle.physics.rigid_body import G_M_S2


@njit(cache=True)
def _stage(st, wrench, k, edu):
    """One RK4 stage's derivative: rigid_body.derivative + rig.constrain_derivative on floats.

    `st` = (q (4), ω (3)); `wrench` = (T, τ_b (3)) with the wind; `k` = (1/m, Ixx, Iyy, Izz, Iyy−Izz,
    Izz−Ixx, Ixx−Iyy). Returns (a_x, a_y, a_z, q̇ (4), ω̇ (3), cos²θ); cos²θ < _MIN_COS2_PITCH in
    educational mode means the yaw lock is singular (the caller raises)."""
    w, x, y, z, p, q, r = st
    thr, tx, ty, tz = wrench
    inv_m, ixx, iyy, izz, iyz, izx, ixy = k
    ww, xx, yy, zz = w * w, x * x, y * y, z * z
    xz, wy_, yz, wx_ = x * z, w * y, y * z, w * x
    nn = 1.0 / (ww + xx + yy + zz)
    r33 = (ww - xx - yy + zz) * nn
    a = thr * inv_m
    ay = -a * (2.0 * (yz - wx_) * nn)
    az = G_M_S2 - a * r33
    dp = (tx + iyz * q * r) / ixx
    dq = (ty + izx * r * p) / iyy
    dr = (tz + ixy * p * q) / izz
    cc = 1.0
    if edu:
        ax = 0.0
        r31 = 2.0 * (xz - wy_) * nn
        r32 = 2.0 * (yz + wx_) * nn
        cc = r32 * r32 + r33 * r33
        if cc < _MIN_COS2_PITCH:
            return ax, ay, az, 0.0, 0.0, 0.0, 0.0, dp, dq, dr, cc
        cth = math.sqrt(cc)
        a2 = r32 / cc
        a3 = r33 / cc
        sth = -r31
        psi_dot = a2 * q + a3 * r
        theta_dot = (r33 * q - r32 * r) / cth
        phi_dot = p + sth * psi_dot
        adot_w = theta_dot * (phi_dot / cth + psi_dot * sth / cth)
        lam = -(a2 * dq + a3 * dr + adot_w) / (a2 * a2 / iyy + a3 * a3 / izz)
        dq += lam * a2 / iyy
        dr += lam * a3 / izz
    else:
        ax = -a * (2.0 * (xz + wy_) * nn)
    dw = 0.5 * (-x * p - y * q - z * r)
    dx = 0.5 * (w * p + y * r - z * q)
    dy = 0.5 * (w * q - x * r + z * p)
    dz = 0.5 * (w * r + x * q - y * p)
    return ax, ay, az, dw, dx, dy, dz, dp, dq, dr, cc


@njit(cache=True)
def _project(q0, qn, nq, nr, iyy, izz):
    """rig.project_list's attitude part: yaw back to the pre-step yaw (of quaternion `q0`), ψ̇ removed
    in the inertia metric. `qn`, (nq, nr): the step's new quaternion and rates q, r."""
    w0, x0, y0, z0 = q0
    nw, nx, ny, nz = qn
    psi_hold = math.atan2(2.0 * (w0 * z0 + x0 * y0), 1.0 - 2.0 * (y0 * y0 + z0 * z0))
    psi = math.atan2(2.0 * (nw * nz + nx * ny), 1.0 - 2.0 * (ny * ny + nz * nz))
    dpsi = psi - psi_hold
    if dpsi != 0.0:
        cr = math.cos(0.5 * dpsi)
        sn = -math.sin(0.5 * dpsi)
        nw, nx, ny, nz = (cr * nw - sn * nz, cr * nx - sn * ny, cr * ny + sn * nx, cr * nz + sn * nw)
    r32 = 2.0 * (ny * nz + nw * nx)
    r33 = nw * nw - nx * nx - ny * ny + nz * nz
    cc = r32 * r32 + r33 * r33
    a2 = r32 / cc
    a3 = r33 / cc
    psi_dot = a2 * nq + a3 * nr
    if psi_dot != 0.0:
        k = psi_dot / (a2 * a2 / iyy + a3 * a3 / izz)
        nq -= k * a2 / iyy
        nr -= k * a3 / izz
    return nw, nx, ny, nz, nq, nr


@njit(cache=True)
def _contact(s, thrust_n, m, before):
    """ground.contact on the step's new (position, velocity, quaternion, ω) `s` (13 floats), the same
    arithmetic; `before` = the pre-step (x, y, quaternion)."""
    px, py, _, vx, vy, vz, w, x, y, z, p, q, r = s
    if vz > 0.0:
        vz = 0.0
    if thrust_n * (w * w - x * x - y * y + z * z) <= m * G_M_S2:
        px, py, w, x, y, z = before
        half_yaw = 0.5 * math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        return (px, py, 0.0, 0.0, 0.0, 0.0, math.cos(half_yaw), 0.0, 0.0, math.sin(half_yaw), 0.0, 0.0, 0.0)
    return (px, py, 0.0, vx, vy, vz, w, x, y, z, p, q, r)


@njit(cache=True)
def _steps(s, c, prm, n_sub, edu):
    """`n_sub` RK4 steps (see :func:`control_steps`); returns (cos²θ, state tuple): cos²θ below
    _MIN_COS2_PITCH means the rig went singular (the state is then meaningless)."""
    ixx, iyy, izz, d, km, tau_m, m, wx, wy, wz, dt = prm
    c1, c2, c3, c4 = c
    eh = ef = 0.0
    if tau_m > 0.0:
        eh = math.exp(-0.5 * dt / tau_m)
        ef = eh * eh
    tc, xc = c1 + c2 + c3 + c4, d * (c1 + c2 - c3 - c4)
    yc, zc = d * (c1 + c4 - c2 - c3), km * (c2 + c4 - c1 - c3)
    k = (1.0 / m, ixx, iyy, izz, iyy - izz, izz - ixx, ixx - iyy)
    h, s6 = 0.5 * dt, dt / 6.0
    px, py, pz, vx, vy, vz, w0, x0, y0, z0, p0, q0, r0, f1, f2, f3, f4 = s
    for _ in range(n_sub):
        # --- motor wrench (exact lag) at the stage times 0, dt/2, dt
        t0, tx0, ty0, tz0 = tc, xc, yc, zc
        if tau_m > 0.0:
            t0, tx0 = f1 + f2 + f3 + f4, d * (f1 + f2 - f3 - f4)
            ty0, tz0 = d * (f1 + f4 - f2 - f3), km * (f2 + f4 - f1 - f3)
        dT, dX, dY, dZ = t0 - tc, tx0 - xc, ty0 - yc, tz0 - zc
        thr_h, tx_h, ty_h, tz_h = tc + dT * eh, xc + dX * eh + wx, yc + dY * eh + wy, zc + dZ * eh + wz
        thr_f, tx_f, ty_f, tz_f = tc + dT * ef, xc + dX * ef + wx, yc + dY * ef + wy, zc + dZ * ef + wz
        # --- the four stages: y0, y0 + h k1, y0 + h k2 (wrench at dt/2), y0 + dt k3 (wrench at dt)
        wr_h, wr_f = (thr_h, tx_h, ty_h, tz_h), (thr_f, tx_f, ty_f, tz_f)
        ax1, ay1, az1, dw1, dx1, dy1, dz1, dp1, dq1, dr1, cc1 = _stage(
            (w0, x0, y0, z0, p0, q0, r0), (t0, tx0 + wx, ty0 + wy, tz0 + wz), k, edu)
        ax2, ay2, az2, dw2, dx2, dy2, dz2, dp2, dq2, dr2, cc2 = _stage(
            (w0 + h * dw1, x0 + h * dx1, y0 + h * dy1, z0 + h * dz1, p0 + h * dp1, q0 + h * dq1, r0 + h * dr1),
            wr_h, k, edu)
        ax3, ay3, az3, dw3, dx3, dy3, dz3, dp3, dq3, dr3, cc3 = _stage(
            (w0 + h * dw2, x0 + h * dx2, y0 + h * dy2, z0 + h * dz2, p0 + h * dp2, q0 + h * dq2, r0 + h * dr2),
            wr_h, k, edu)
        ax4, ay4, az4, dw4, dx4, dy4, dz4, dp4, dq4, dr4, cc4 = _stage(
            (w0 + dt * dw3, x0 + dt * dx3, y0 + dt * dy3, z0 + dt * dz3, p0 + dt * dp3, q0 + dt * dq3,
             r0 + dt * dr3), wr_f, k, edu)
        cmin = min(cc1, cc2, cc3, cc4)
        if cmin < _MIN_COS2_PITCH:
            return cmin, s
        # --- combine (ṗ = v at each stage)
        vy2, vz2, vy3, vz3 = vy + h * ay1, vz + h * az1, vy + h * ay2, vz + h * az2
        vy4, vz4 = vy + dt * ay3, vz + dt * az3
        npy, npz = py + s6 * (vy + 2.0 * (vy2 + vy3) + vy4), pz + s6 * (vz + 2.0 * (vz2 + vz3) + vz4)
        nvy, nvz = vy + s6 * (ay1 + 2.0 * (ay2 + ay3) + ay4), vz + s6 * (az1 + 2.0 * (az2 + az3) + az4)
        npx, nvx = px, 0.0          # rig: x held, ẋ = 0 (project_list)
        if not edu:
            vx2, vx3, vx4 = vx + h * ax1, vx + h * ax2, vx + dt * ax3
            npx, nvx = px + s6 * (vx + 2.0 * (vx2 + vx3) + vx4), vx + s6 * (ax1 + 2.0 * (ax2 + ax3) + ax4)
        nw, nx = w0 + s6 * (dw1 + 2.0 * (dw2 + dw3) + dw4), x0 + s6 * (dx1 + 2.0 * (dx2 + dx3) + dx4)
        ny, nz = y0 + s6 * (dy1 + 2.0 * (dy2 + dy3) + dy4), z0 + s6 * (dz1 + 2.0 * (dz2 + dz3) + dz4)
        np_, nq = p0 + s6 * (dp1 + 2.0 * (dp2 + dp3) + dp4), q0 + s6 * (dq1 + 2.0 * (dq2 + dq3) + dq4)
        nr = r0 + s6 * (dr1 + 2.0 * (dr2 + dr3) + dr4)
        inv = 1.0 / math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        nw, nx, ny, nz = nw * inv, nx * inv, ny * inv, nz * inv
        if tau_m > 0.0:
            f1, f2, f3, f4 = c1 + (f1 - c1) * ef, c2 + (f2 - c2) * ef, c3 + (f3 - c3) * ef, c4 + (f4 - c4) * ef
        else:
            f1, f2, f3, f4 = c1, c2, c3, c4
        if edu:
            nw, nx, ny, nz, nq, nr = _project((w0, x0, y0, z0), (nw, nx, ny, nz), nq, nr, iyy, izz)
        new = (npx, npy, npz, nvx, nvy, nvz, nw, nx, ny, nz, np_, nq, nr)
        if npz >= 0.0:
            new = _contact(new, thr_f, m, (px, py, w0, x0, y0, z0))
        px, py, pz, vx, vy, vz, w0, x0, y0, z0, p0, q0, r0 = new
    return 1.0, (px, py, pz, vx, vy, vz, w0, x0, y0, z0, p0, q0, r0, f1, f2, f3, f4)


def control_steps(s: list, c: tuple, dt: float, n_sub: int, af, edu: bool, m: float,
                  wind) -> list:
    """`n_sub` RK4 steps of `dt` on a 17-float list (the control step's hot path).

    Bit-for-bit the same arithmetic as `n_sub` calls of integrator.rk4_step (same operations
    in the same order; tests/test_sim_fastpath.py and tests/test_sim_physics.py check
    equality), with the stage derivatives (rigid_body.derivative, rig.constrain_derivative),
    the motor lag (motors.lag_wrenches), the rig projection (rig.project_list) and the ground
    contact (ground.contact) written out on floats and compiled. In educational mode the world-x
    position and velocity arithmetic is skipped: the projection overwrites both.

    `af`: integrator.Airframe; `wind`: body torque (3,) held over the steps.
    Raises rig.RigSingularError when the educational rig reaches pitch ±90°.
    """
    wx, wy, wz = wind
    mo, i = af.motors, af.inertia
    prm = (float(i.ixx), float(i.iyy), float(i.izz), float(mo.arm_d), float(mo.km), float(mo.tau_m), float(m),
           float(wx), float(wy), float(wz), float(dt))
    c1, c2, c3, c4 = c
    cc, out = _steps(tuple(map(float, s)), (float(c1), float(c2), float(c3), float(c4)), prm, int(n_sub), bool(edu))
    if cc < _MIN_COS2_PITCH:
        raise singular_error(cc)
    return list(out)


_WARM: list[bool] = []     # warm_up ran in this process


def warm_up() -> None:
    """Load the compiled loop now (or compile it, without a cache) rather than on the first control step:
    numba's start-up (~0.35 s, more on a loaded machine) would otherwise stall the vehicle's first step
    past a ground station's link-lost timeout. Once per process; the same argument types as the flight's."""
    if not _WARM:
        s = (0.0,) * 6 + (1.0, 0.0, 0.0, 0.0) + (0.0,) * 7
        _steps(s, (1.0, 1.0, 1.0, 1.0), (0.02, 0.02, 0.04, 0.1, 0.01, 0.02, 1.0, 0.0, 0.0, 0.0, 1e-3), 1, True)
        _WARM.append(True)
