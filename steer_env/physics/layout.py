"""The kernel's arrays, described once: the columns of the state ``S`` (``S_*``, ``NS``),
the parameters ``P`` (``P_*``, ``NP``; ``steer_env.batch.pack_params`` fills them) and the
record ``REC`` (``R_*``, ``NREC``), the failure codes (``FAIL_*``, ``FAILURE_NAMES``) and the
constants the kernel's arithmetic shares with ``steer_env.params``.

No numba code here, but the compiled modules freeze these values into their machine code, so
each lists this module among the sources it is compiled against (``steer_env.physics.jit_sources``).
"""

from __future__ import annotations

# --- state columns -------------------------------------------------------------------------------
S_T = 0
S_PSI = 1
S_PSI_DOT = 2
S_PHI = 3
S_PHI_DOT = 4
S_VY = 5
S_R = 6
S_X = 7
S_Y = 8
S_YAW = 9
S_COS = 10
S_SIN = 11
S_XDOT = 12
S_YDOT = 13
S_FVY_PREV = 14  # v_y' of the previous substep (AB2)
S_FYAW_PREV = 15  # yaw acceleration r' of the previous substep (AB2)
S_AY = 16
S_D = 17
S_MPHI = 18
S_INT_PSIDOT2 = 19
S_KMAX2 = 20
S_AYMAX = 21
S_PEN_D = 22
S_PEN_AY = 23
S_FAIL = 24
S_FAIL_T = 25
S_FAIL_PROGRESS = 26
S_DONE = 27
S_NSUB = 28
S_STARTED = 29
S_DGATE = 30
S_MD = 31
S_PROGRESS = 32
S_DGATE_MIN = 33
S_FVY = 34
S_FYAW = 35
# twin-track only (0 in single-track rows)
S_ROLL = 36  # roll angle of the sprung mass [rad], > 0 leaning right (outward when a_y > 0)
S_ROLL_RATE = 37
S_FROLL = 38  # roll acceleration on the current state
S_FROLL_PREV = 39  # ... of the previous substep (AB2)
S_AY_PREV = 40  # a_y of the force evaluation before S_AY's (extrapolates the load transfer)
S_FZ_FL = 41  # wheel loads [N]: front left, front right, rear left, rear right
S_FZ_FR = 42
S_FZ_RL = 43
S_FZ_RR = 44
NS = 45

# --- parameter columns ---------------------------------------------------------------------------
P_GEAR = 0
P_STIFFNESS = 1
P_FREEPLAY = 2
P_MK = 3
P_MS = 4
P_IPHI = 5
P_MU = 6
P_KSC = 7
P_WSTRIBECK = 8
P_IPSI = 9
P_CPSI = 10
P_MASS = 11
P_IZ = 12
P_LF = 13
P_LR = 14
P_HALF_LEN = 15
P_HALF_W = 16
P_TRAIL = 17
P_LINEAR = 18
P_CF = 19
P_CR = 20
P_BF = 21
P_BR = 22
P_CSHAPE = 23
P_CURVATURE = 24
P_DF = 25
P_DR = 26
P_V = 27
P_AYLIM = 28
P_TMAX = 29
P_TORQUE_MODE = 30
P_STOP_ON_VIOLATION = 31
P_X_FINISH = 32
P_X0 = 33
P_Y0 = 34
P_PSI_MAX = 35
# twin-track (``twin_track_forces``); single-track rows carry them unused
P_MODEL = 36  # 0 single-track, 1 twin-track
P_TRACK_F = 37
P_TRACK_R = 38
P_FZ_F = 39  # static axle loads [N]
P_FZ_R = 40
P_ROAD_MU = 41
P_KY_A4 = 42  # C_alpha(F_z) ~ sin(a4 * atan(a5 * F_z))
P_KY_A5 = 43
P_LT_F = 44  # direct (geometric + unsprung) load transfer per a_y [kg], front and rear
P_LT_R = 45
P_ROLL_KF = 46
P_ROLL_KR = 47
P_ROLL_CF = 48
P_ROLL_CR = 49
P_ROLL_MH = 50  # m_s h' [kg m]
P_ROLL_I = 51  # effective roll inertia [kg m^2]
NP = 52

# --- record columns ------------------------------------------------------------------------------
R_T = 0
R_PSI = 1
R_PSI_DOT = 2
R_PHI = 3
R_PHI_DOT = 4
R_X = 5
R_Y = 6
R_YAW = 7
R_VY = 8
R_R = 9
R_AY = 10
R_D = 11
R_MPHI = 12
R_MD = 13
R_ROLL = 14  # twin-track: roll angle [rad] and wheel loads [N] (0 for single-track)
R_FZ_FL = 15
R_FZ_FR = 16
R_FZ_RL = 17
R_FZ_RR = 18
NREC = 19

# --- failure codes -------------------------------------------------------------------------------
FAIL_NONE = 0
FAIL_BOUNDARY = 1
FAIL_LATERAL_ACCELERATION = 2
FAIL_HEADING = 3
FAIL_TIME_LIMIT = 4
FAIL_DIVERGED = 5
MAX_PHI_RAD = 10.0  # a steered-wheel angle beyond this means the integration diverged
GRAVITY_MPS2 = 9.81  # = steer_env.params.GRAVITY_MPS2 (a test checks)
FAILURE_NAMES = {
    FAIL_NONE: None,
    FAIL_BOUNDARY: "boundary",
    FAIL_LATERAL_ACCELERATION: "lateral_acceleration",
    FAIL_HEADING: "heading",
    FAIL_TIME_LIMIT: "time_limit",
    FAIL_DIVERGED: "diverged",
}



def columns() -> dict[str, int]:
    """Every column constant of the state (``S_*``, ``NS``), parameter (``P_*``, ``NP``) and
    record (``R_*``, ``NREC``) layouts, by name."""
    return {k: v for k, v in globals().items()
            if (k.split("_")[0] in ("S", "P", "R") and k[1] == "_" and isinstance(v, int))
            or k in ("NS", "NP", "NREC")}
