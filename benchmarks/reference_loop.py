"""The experiment-1 closed loop written the straightforward way, for the speed comparison.

Plain Python controllers and ``scipy.integrate.solve_ivp`` (RK45, tight tolerances)
once per control step with the command held. Written independently of formflight's
kernel (it shares no code with it) so that it also cross-checks the trajectories.
NSTSTSM (33)-(34) with the paper's gains, observer (21), a second-order command filter
on phi_d, theta_d from (4); Table 1 plant; circle reference.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

M, G, ARM, IX, IY, IZ, KD, KT = 2.0, 9.8, 0.2, 1.25, 1.25, 2.5, 0.01, 0.01
BETA = [5, 5, 5, 15, 15, 15]
K1 = [8, 8, 5, 30, 30, 30]
K2 = [1, 1, 1, 10, 10, 10]
K3 = [2, 2, 2, 5, 5, 5]
PQ = 7 / 5
KD1, KD2, GD = 4.0, 200.0, 5 / 7
WN, ZETA = 100.0, 0.9
W = 2 * math.pi / 5
TILT = math.radians(60)


def sig(x: float, a: float) -> float:
    return math.copysign(abs(x) ** a, x) if x != 0 else 0.0


def sgn(x: float) -> float:
    return 1.0 if x > 0 else -1.0 if x < 0 else 0.0


def reference(t: float):
    p = [math.sin(W * t), math.cos(W * t), 1.0]
    v = [W * math.cos(W * t), -W * math.sin(W * t), 0.0]
    a = [-W * W * math.sin(W * t), -W * W * math.cos(W * t), 0.0]
    return p, v, a


def drift(v: list[float]) -> list[float]:
    return [-KD / M * v[0], -KD / M * v[1], -KD / M * v[2],
            v[4] * v[5] * (IY - IZ) / IX - KT / IX * v[3],
            v[3] * v[5] * (IZ - IX) / IY - KT / IY * v[4],
            v[3] * v[4] * (IX - IY) / IZ - KT / IZ * v[5]]


class NSTSTSMController:
    """The cascade as a plain Python object: position law, (4), attitude law."""

    b = [1.0, 1.0, 1.0, ARM / IX, ARM / IY, 1 / IZ]

    def law(self, j: int, e1: float, e2: float, z: float) -> tuple[float, float]:
        s = e1 + sig(e2, PQ) / BETA[j]
        w = -BETA[j] / PQ * sig(e2, 2 - PQ) - K1[j] * math.sqrt(s * s + K3[j] * abs(s)) * sgn(s) + z
        return w, s

    def command(self, t: float, y: np.ndarray) -> tuple[list[float], list[float]]:
        x, v = y[0:6], y[6:12]
        dhat, z, filt = y[18:24], y[24:30], y[30:34]
        f = drift(list(v))
        p, vr, ar = reference(t)
        acc = []
        for j in range(3):
            w, _ = self.law(j, x[j] - p[j], v[j] - vr[j], z[j])
            acc.append(-f[j] + ar[j] - dhat[j] + w)
        ux, uy, uz = acc
        uzg = max(uz + G, 0.1)
        u1 = M * math.sqrt(ux * ux + uy * uy + uzg * uzg)
        phd = max(-TILT, min(TILT, math.asin(max(-1.0, min(1.0, M * (-uy) / u1)))))
        thd = max(-TILT, min(TILT, math.atan(ux / uzg)))
        att_ref = [filt[0], filt[2], 0.0]
        att_rate = [filt[1], filt[3], 0.0]
        att_acc = [WN * WN * (phd - filt[0]) - 2 * ZETA * WN * filt[1],
                   WN * WN * (thd - filt[2]) - 2 * ZETA * WN * filt[3], 0.0]
        u = [u1]
        for a in range(3):
            j = 3 + a
            w, _ = self.law(j, x[j] - att_ref[a], v[j] - att_rate[a], z[j])
            u.append((-f[j] + att_acc[a] - dhat[j] + w) / self.b[j])
        return u, [phd, thd]


def rhs(t: float, y: np.ndarray, u: list[float], cmd: list[float], ctrl: NSTSTSMController) -> np.ndarray:
    x, v = y[0:6], y[6:12]
    xh, dh, filt = y[12:18], y[18:24], y[30:34]
    phi, th, psi = x[3], x[4], x[5]
    rx = math.cos(phi) * math.sin(th) * math.cos(psi) + math.sin(phi) * math.sin(psi)
    ry = math.cos(phi) * math.sin(th) * math.sin(psi) - math.sin(phi) * math.cos(psi)
    rz = math.cos(phi) * math.cos(th)
    f = drift(list(v))
    bu = [rx * u[0] / M, ry * u[0] / M, rz * u[0] / M - G, ARM * u[1] / IX, ARM * u[2] / IY, u[3] / IZ]
    dy = np.zeros(34)
    dy[0:6] = v
    for j in range(6):
        dy[6 + j] = f[j] + bu[j]
        e = xh[j] - v[j]
        dy[12 + j] = f[j] + bu[j] + dh[j] - KD1 * (sig(e, GD) + e)
        dy[18 + j] = -KD2 * (GD * sig(e, 2 * GD - 1) + (1 + GD) * sig(e, GD) + e)
    p, vr, _ = reference(t)
    att_ref = [filt[0], filt[2], 0.0]
    att_rate = [filt[1], filt[3], 0.0]
    for j in range(6):
        if j < 3:
            e1, e2 = x[j] - p[j], v[j] - vr[j]
        else:
            e1, e2 = x[j] - att_ref[j - 3], v[j] - att_rate[j - 3]
        s = e1 + sig(e2, PQ) / BETA[j]
        dy[24 + j] = -K2[j] * sgn(s)
    for a in range(2):
        dy[30 + 2 * a] = filt[2 * a + 1]
        dy[31 + 2 * a] = WN * WN * (cmd[a] - filt[2 * a]) - 2 * ZETA * WN * filt[2 * a + 1]
    return dy


def simulate(t_final: float, dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Run the loop; returns (time, positions) sampled at the control steps."""
    ctrl = NSTSTSMController()
    y = np.zeros(34)
    n = int(round(t_final / dt))
    ts = np.arange(n + 1) * dt
    pos = np.empty((n + 1, 3))
    pos[0] = y[0:3]
    for k in range(n):
        u, cmd = ctrl.command(ts[k], y)
        sol = solve_ivp(rhs, (ts[k], ts[k + 1]), y, method="RK45", rtol=1e-10, atol=1e-12, args=(u, cmd, ctrl))
        y = sol.y[:, -1]
        pos[k + 1] = y[0:3]
    return ts, pos
