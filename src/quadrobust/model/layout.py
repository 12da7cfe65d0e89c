"""Index layout of the arrays that cross into the Numba kernels.

Channel order is j = 0..5 = (x, y, z, phi, theta, psi) everywhere: in the state, the
disturbances, the gains and the logs. The spec's Eq. (38) order X1..X12 = (phi, dphi, theta,
dtheta, psi, dpsi, x, dx, y, dy, z, dz) is only a relabelling of this one (docs/equations.md).
"""

CHANNELS = ("x", "y", "z", "phi", "theta", "psi")
N_CHANNELS = 6
# state = [q_0..q_5, dq_0..dq_5]
STATE_NAMES = CHANNELS + tuple("d" + c for c in CHANNELS)
N_STATE = 12
X, Y, Z, PHI, THETA, PSI = range(6)

# Vehicle parameter vector (plant or controller nominal); SI units.
P_MASS = 0
P_GRAVITY = 1
P_ARM = 2
P_IXX = 3
P_IYY = 4
P_IZZ = 5
P_JR = 6
P_THRUST = 7  # b, N s^2
P_DRAG = 8  # d, N m s^2
P_KDX = 9  # linear translational drag k_dx, k_dy, k_dz (N s/m): indices 9..11
P_KDPHI = 12  # quadratic angular drag k_dphi, k_dtheta, k_dpsi: indices 12..14
P_DRAG_PHYSICAL = 15  # 0: chapter's -k*w^2 (E4, default); 1: physical -k*w*|w|
P_LIMITS_ON = 16  # 0/1 rotor-speed limits
P_OMEGA_MIN = 17
P_OMEGA_MAX = 18
# derived coefficients, filled by model.vehicle.derive() from the entries above (never by hand):
# the kernels multiply by them instead of dividing by parameters in every evaluation.
P_INV_MASS = 19
P_INV_IXX = 20  # 1/Ixx, 1/Iyy, 1/Izz: indices 20..22
P_A1 = 23  # a1, b1, c1 = (Iyy-Izz)/Ixx, (Izz-Ixx)/Iyy, (Ixx-Iyy)/Izz: 23..25
P_A2 = 26  # a2, b2 = Jr/Ixx, Jr/Iyy: 26..27
P_A3 = 28  # a3, b3, c3 = k_dphi/Ixx, k_dtheta/Iyy, k_dpsi/Izz: 28..30
P_KDX_M = 31  # k_dx/m, k_dy/m, k_dz/m: 31..33
P_INV_4B = 34  # 1/(4b), 1/(4d), 1/(2bl): the inverse mixer's coefficients (spec §1.3)
P_INV_4D = 35
P_INV_2BL = 36
N_PARAMS = 37

# Reference vector handed to a controller at each sample: r, dr, ddr of (x, y, z, psi).
REF_CHANNELS = ("x", "y", "z", "psi")
N_REF = 12

INPUT_NAMES = ("u_m", "u_phi", "u_theta", "u_psi")
ROTOR_NAMES = ("w1", "w2", "w3", "w4")
