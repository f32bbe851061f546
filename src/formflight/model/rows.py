"""The rows the model's compiled functions read: a vehicle's parameters, a reference axis, a
disturbance segment.

The compiled plant (:mod:`formflight.model.dynamics`), the reference
(:mod:`formflight.model.trajectories`) and the disturbances (:mod:`formflight.model.disturbances`)
take their data as flat float rows, each field at the index named here. The configuration
dataclasses know nothing of these rows: :mod:`formflight.sim.packing` writes them, and
:func:`parameter_row` computes the derived ratios of (2) and (5) that the plant multiplies by.
"""

from __future__ import annotations

# vehicle parameter row: the 8 physical parameters, then derived ratios (precomputed once so
# that the step multiplies instead of dividing)
P_M, P_G, P_L, P_IX, P_IY, P_IZ, P_KD, P_KT = range(8)
P_INVM = 8  # 1/m
P_KDM = 9  # kd/m
P_CX, P_CY, P_CZ = 10, 11, 12  # (Iy-Iz)/Ix, (Iz-Ix)/Iy, (Ix-Iy)/Iz
P_KTX, P_KTY, P_KTZ = 13, 14, 15  # ktau/Ix, ktau/Iy, ktau/Iz
P_BX, P_BY, P_BZ = 16, 17, 18  # l/Ix, l/Iy, 1/Iz: the input gains b of (5)
NP = 19

# reference row per axis (x, y, z, psi): p(t) = c0 + c1 t + c2 t^2 + A sin(w t + ph), plus a step of
# size R_SZ from time R_TS on (inf: none)
R_C0, R_C1, R_C2, R_A, R_W, R_PH, R_TS, R_SZ = range(8)
NR = 8

# disturbance segment: active for t0 <= t < t1: offset + amp sin(w t + ph)
D_T0, D_T1, D_OFF, D_AMP, D_W, D_PH = range(6)
ND = 6


def parameter_row(params) -> list[float]:
    """The parameter row of a :class:`formflight.model.params.VehicleParams`.

    ``[m, g, l, Ix, Iy, Iz, kd, ktau]``, then ``1/m``, ``kd/m``, the inertia ratios
    ``(Iy - Iz)/Ix, (Iz - Ix)/Iy, (Ix - Iy)/Iz`` of (2), ``ktau/Ix, ktau/Iy, ktau/Iz`` and the
    input gains ``b = [l/Ix, l/Iy, 1/Iz]`` of (5).

    Parameters
    ----------
    params : VehicleParams

    Returns
    -------
    list of float
        :data:`NP` values, field ``P_*`` at index ``P_*``.
    """
    m, g, l = params.mass, params.gravity, params.arm_length
    ix, iy, iz = params.inertia
    kd, kt = params.drag_translational, params.drag_rotational
    return [m, g, l, ix, iy, iz, kd, kt, 1.0 / m, kd / m, (iy - iz) / ix, (iz - ix) / iy, (ix - iy) / iz,
            kt / ix, kt / iy, kt / iz, l / ix, l / iy, 1.0 / iz]


# the full rigid body's state (formflight.model.rigid_body): position and velocity (inertial,
# z up), the attitude quaternion (w, x, y, z; body to inertial), body rates, four rotor speeds
F_POS, F_VEL, F_QUAT, F_RATE, F_ROTOR = 0, 3, 6, 10, 13
NF = 17

# the full rigid body's parameter row: mass, gravity, inertia, the paper's drags (the
# translational one only without rotor drag), the rotors, the mixer M and its inverse
B_M, B_G, B_IX, B_IY, B_IZ, B_KD, B_KT = range(7)
B_ROTORS = 7  # 1.0: rotor speeds are the inputs; 0.0: the wrench is applied as commanded
B_KF = 8  # thrust coefficient k_f
B_KRD = 9  # rotor drag k_rd
B_JR = 10  # rotor inertia J_r
B_TAU = 11  # motor time constant
B_WMIN = 12
B_WMAX = 13
B_MIX = 14  # 16: the mixer M (row-major): wrench = M f
B_MINV = 30  # 16: its inverse
B_SPIN = 46  # 4: each rotor's spin sign s_i (that of its drag torque on the body)
NB = 50
