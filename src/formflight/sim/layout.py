"""Packed-array layout shared by the engine and the step-by-step controllers.

Arrays have a fixed axis order ``(run, vehicle, field)``. The fields of one
vehicle's closed-loop state (``NS`` floats):

==========  =====================================================
index       content
==========  =====================================================
0-5         x1 = [x, y, z, phi, theta, psi]
6-11        x2 = x1'
12-17       observer velocity estimate x2_hat (21)
18-23       observer disturbance estimate d_hat (21)
24-29       super-twisting integrator z of (34) (STSM, NSTSTSM)
30-35       attitude command filter: [phi: y0, y1, y2], [theta: y0, y1, y2]
36-39       actuator outputs [u1, u2, u3, u4] behind a first-order lag (when the lag is > 0)
40-42       follower reference pose (X_r, Y_r, psi_r) driven by (6)
43-45       integral of the formation error e_m, for s_m of (54)
46-48       formation super-twisting integrator z_m of (55)
49-54       formation output filter: [v_x, v_y, w] each (y0, y1)
55-59       a follower's altitude channel: reference altitude z_r, integral of e_z, z_m of e_z,
            output filter of w_z (y0, y1) (``FollowerSpec.altitude = 'formation'``)
60-65       a registered law's second state z2 per channel (its first is z, 24-29)
==========  =====================================================
"""

# The model's rows (vehicle parameters P_*, reference axis R_*, disturbance segment D_*) and the
# laws' codes, named here too so that the kernel reads every index from this one module.
from ..control.codes import K_FNTSM, K_GEOMETRIC, K_NSTSTSM, K_REGISTERED, K_STSM, K_TSM, MAX_GAINS  # noqa: F401
from ..model.rows import *  # noqa: F403

# closed-loop state of one vehicle
X1 = 0
X2 = 6
# the plant's states within it: positions and Euler angles (x1), then their rates (x2)
PX, PY, PZ, PHI, THETA, PSI = range(6)
VX, VY, VZ, PHI_RATE, THETA_RATE, PSI_RATE = range(6, 12)
XHAT = 12
DHAT = 18
ZI = 24
FILT = 30
ACT = 36
POSE = 40
IEM = 43
ZM = 46
UMF = 49
ALT = 55  # a follower's altitude channel (5): z_r, integral of e_z, z_m, filter y0, y1 (integrated where it is on)
ALT_ZR, ALT_IE, ALT_ZM, ALT_Y0, ALT_Y1 = range(5)
ZJ = 60  # a registered law's second state per channel (integrated only where the law keeps two)
NS = 66
NPLANT = 12

# integer settings of one vehicle
I_KIND = 0  # controller kind (ControllerKind)
I_OBS = 1  # 1: observer compensation on
I_FILT = 2  # command filter kind (FilterKind)
I_LEADER = 3  # leader's vehicle index, -1 for none
I_ROOT = 4  # index of the formation's root (whose trajectory gives z_d)
I_ALT = 5  # a follower's altitude: 0 the root's z_d plus its offset, 1 the formation law on lam_z
I_FLAW = 6  # a follower's formation law: 0 leader-follower (54)-(55), 1 consensus over its neighbours
I_NBR = 7  # MAX_NEIGHBOURS: a consensus follower's neighbours (vehicle indices, -1 for none)
MAX_NEIGHBOURS = 6
NI = I_NBR + MAX_NEIGHBOURS

# float gains of one vehicle
G_SURF = 0  # 6: beta (NSTSTSM, TSM), c (STSM), b (FNTSM)
G_K1 = 6  # 6: k1 (NSTSTSM, STSM), ka (FNTSM), k (TSM)
G_K2 = 12  # 6: k2 (NSTSTSM, STSM), kb (FNTSM)
G_K3 = 18  # 6: k3 (NSTSTSM)
G_PQ = 24  # p1/q1 (NSTSTSM), p/q (FNTSM, TSM)
G_A = 25  # FNTSM a
G_G1 = 26  # FNTSM gamma1
G_R = 27  # FNTSM reaching exponent r
G_EPS = 28  # TSM singularity guard on |e1|
G_BE = 29  # 6: band on e2 (0: as written)
G_BS = 35  # 6: band on s (0: as written)
G_KD1 = 41  # 6
G_KD2 = 47  # 6
G_GD = 53
G_FWN = 54  # attitude command filter natural frequency, rad/s
G_FZ = 55  # its damping
G_FL = 56  # Levant differentiator Lipschitz constant
G_MWN = 57  # formation output filter natural frequency
G_MZ = 58  # its damping
G_CM = 59  # 3
G_KM1 = 62  # 3
G_KM2 = 65  # 3
G_KM3 = 68  # 3
G_BM = 71  # band on s_m
G_PSIRD = 72
G_TILT = 73
G_UZF = 74
G_U1MIN = 75
G_U1MAX = 76
G_U23MAX = 77
G_U4MAX = 78
G_TAU = 79  # actuator (motor) time constant, s; 0: ideal actuators
G_P = 80  # NSTSTSM p1 as a float (0 for the other laws): the pow-free sign test of z'
G_Q = 81  # NSTSTSM q1
G_FMAX = 82  # thrust of each of four rotors, N (inf: no rotors; formflight.model.rotors)
G_KAPPA = 83  # the propellers' drag-torque to thrust ratio, m
G_AW = 84  # 1.0: the super-twisting integrators stop where the input they drive is saturated
G_LAW = 85  # a registered law's gains: MAX_GAINS per channel, channel j from G_LAW + MAX_GAINS j
# a follower's altitude channel (54)-(55) on lam_z: c, k1, k2, k3
G_CZ = G_LAW + 6 * MAX_GAINS
G_KZ1 = G_CZ + 1
G_KZ2 = G_CZ + 2
G_KZ3 = G_CZ + 3
# a follower's desired offsets DES (4): leader-follower (lam_xd, lam_yd, dz from the root, dz from its
# leader); consensus (its slot's x, y, z from the root on the formation's axes, 0). Before a change:
G_DES = G_CZ + 4  # 4
G_DES_TO = G_DES + 4  # 4: after the change
G_CHANGE_AT = G_DES + 8  # start of the change, s (inf: none)
G_CHANGE_FOR = G_DES + 9  # its duration, s
NG = G_DES + 10

# one vehicle's reference (the time cache's ``ref`` and the update's ``r``): a trajectory's
# position, velocity and acceleration, then psi_d and its two rates
REF_POS = 0  # 3
REF_VEL = 3  # 3
REF_ACC = 6  # 3
REF_PSI = 9
REF_PSI_RATE = 10
REF_PSI_ACC = 11
NREF_TRAJECTORY = 12  # the fields above: what a trajectory gives
# a follower's desired offsets DES at this time (4, see G_DES) and their rates (4)
REF_DES = 12
REF_DES_RATE = 16
NREF = 20
# the attitude reference of an update: angles (phi, theta, psi), their rates, their accelerations
AR_ANG = 0  # 3
AR_RATE = 3  # 3
AR_ACC = 6  # 3
NAR = 9
# a command filter channel's states, from its base (FILT for phi, FILT + FILT_STRIDE for theta)
FILT_STRIDE = 3
FILT_Y0, FILT_Y1, FILT_Y2 = range(3)
# a formation output filter channel's states (y0, y1), from UMF + 2 a
UMF_STRIDE = 2

# held outputs of one vehicle's controller (zero-order hold between updates)
H_U = 0  # 4: u1, u2, u3, u4 applied
H_ATTCMD = 4  # 2: phi_d, theta_d from (4): the command filter's input
H_UM = 6  # 3: formation output u_m = [v_Fx, v_Fy, w_F]
H_V = 9  # 3: virtual control ux, uy, uz
H_SAT = 12  # 4: where the limits cut u1, u2, u3, u4: +1 (command above), -1 (below), 0 (as commanded)
H_WZ = 16  # a follower's altitude output w_z (its reference altitude's rate)
NH = 17

# recorded auxiliary signals of one vehicle
A_U = 0  # 4
A_V = 4  # 3 virtual control
A_RP = 7  # 3 reference position
A_RV = 10  # 3 reference velocity
A_RA = 13  # 3 reference acceleration
A_AR = 16  # 3 attitude reference (filtered phi, theta; psi_d)
A_ARV = 19  # 3 its rate
A_ARA = 22  # 3 its acceleration
A_ATTCMD = 25  # 2 raw phi_d, theta_d from (4)
A_S = 27  # 6 sliding variables
A_D = 33  # 6 true disturbance
A_LAM = 39  # 3 lam_x, lam_y, e_psi
A_EM = 42  # 3 formation errors
A_SM = 45  # 3 formation sliding variables
A_UM = 48  # 3 formation output
A_ALT = 51  # 4 a follower's altitude channel: lam_z, e_z, s_z, w_z
NA = 55


# command filter kinds
F_LINEAR, F_LEVANT = range(2)

# divergence status codes
S_OK, S_NONFINITE, S_BOUND = range(3)

# online summary metrics of one vehicle, updated at every controller update (so a batch can
# run with recording reduced to the end points and still report its figures of merit)
M_TOUT = 0  # 3: last update time with |e_pos_j| > band (convergence time = next update time)
M_SSMAX = 3  # max |e_pos| (norm) for t >= t_steady
M_SSSQ = 4  # sum of |e_pos|^2 for t >= t_steady
M_SSN = 5  # number of samples in that sum
M_ATTMAX = 6  # max roll/pitch error norm for t >= t_steady
M_U1PK = 7  # peak thrust
M_TQPK = 8  # 3: peak |u2|, |u3|, |u4|
NM = 11

# roles of a vehicle in one kernel call (a single formation run can be split by formation level
# into sub-runs on several threads: see formflight.sim.engine and kernel.run_one)
R_SKIP = 0  # not part of this call: neither updated, integrated, nor recorded
R_RUN = 1  # simulated here (and, with a tape slot, its leader-facing states written to the tape)
R_REPLAY = 2  # a leader simulated in an earlier call: its leader-facing states are read from the tape
#: Leader-facing states: what a follower reads of its leader (x, y, psi in (7); x', y', psi'
#: in the formation law's feed-forward; z, z' in the altitude channel's). Tape row q holds state TAPE_STATES[q].
TAPE_STATES = (PX, PY, PSI, VX, VY, PSI_RATE, PZ, VZ)
NT = 8

# scratch of one kernel call (see formflight.sim.engine: the arrays come from the caller): the
# work vector of one vehicle's update or derivative
WK_REF = 0  # NREF: the vehicle's reference
WK_F = WK_REF + NREF  # 6: the drift f of (5)
WK_B = WK_F + 6  # 6: the input gains b, or b u
WK_FORM = WK_B + 6  # NFE: a follower's formation errors
FE_LAM = 0  # 3 of them: lam_x, lam_y, e_psi (7)
FE_EM = 3  # 3: the formation errors e_m (10)
NFE = 6
WK_FM = WK_FORM + NFE  # 3: F_m of (11)
WK_AR = WK_FM + 3  # NAR: the attitude reference
WK_UA = WK_AR + NAR  # 4: the inputs the rotors deliver
NWK = WK_UA + 6
STAGE_RECORDS = 128  # records staged per block before they are written to the column-major recordings

# the batched kernel (formflight.sim.lanes)
LANES = 16  # runs advanced together (a multiple of the vector width)
