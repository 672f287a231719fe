"""Named indices into the flat float64 arrays the jitted kernels use.

The kernels (simulator/kernel.py) are pure functions of (state, inputs, params, dt); numba
needs flat arrays, so every slot gets a name here and no code indexes by bare numbers.

Frames: body FRD, world NED. Quaternion scalar-first (w, x, y, z), rotating body -> world.
"""

from __future__ import annotations

# ---------------------------------------------------------------------------------------------
# State vector x
# ---------------------------------------------------------------------------------------------
X_PN = 0  # position north [m]
X_PE = 1  # position east [m]
X_PD = 2  # position down [m] (ground plane at 0, altitude h = -down)
X_VN = 3  # velocity north [m/s] (world NED)
X_VE = 4
X_VD = 5
X_QW = 6  # attitude quaternion body -> NED, scalar first
X_QX = 7
X_QY = 8
X_QZ = 9
X_P = 10  # body rate about x (roll rate p) [rad/s]
X_Q = 11  # body rate about y (pitch rate q) [rad/s]
X_R = 12  # body rate about z (yaw rate r) [rad/s]
X_W0 = 13  # rotor speeds w1..w3 [rad/s], magnitude (spin sense is in the geometry)
X_I0 = 16  # motor phase-equivalent currents i1..i3 [A]
X_TH0 = 19  # mechanical rotor angles theta_m1..3 [rad], wrapped to [0, 2 pi)
X_ALPHA = 22  # tail servo (rotor 3 tilt) angle alpha [rad], about body x
X_BQ = 23  # battery charge drawn so far [C]
X_BV1 = 24  # battery RC polarisation voltage (the slow part of the sag) [V]
X_BI = 25  # battery current of the last substep [A] (ESC limit uses it; one-substep lag)
X_GROUND = 26  # 1.0 while resting on the ground, else 0.0
NX = 27

# ---------------------------------------------------------------------------------------------
# Input vector u (held constant over one Simulation.step call)
# ---------------------------------------------------------------------------------------------
U_WREF0 = 0  # commanded rotor speeds w_ref1..3 [rad/s]
U_ALPHA_CMD = 3  # commanded tail tilt [rad]
U_WIND_N = 4  # wind velocity NED [m/s] (mean + turbulence + gust)
U_WIND_E = 5
U_WIND_D = 6
U_TAU_X = 7  # external disturbance torque, body FRD [N m]
U_TAU_Y = 8
U_TAU_Z = 9
U_EFF0 = 10  # per-rotor effectiveness 0..1 (0 = motor lost)
U_SERVO_STUCK = 13  # 1.0 = tail servo stuck at U_SERVO_STUCK_RAD
U_SERVO_STUCK_RAD = 14
NU = 15

# ---------------------------------------------------------------------------------------------
# Parameter vector p (packed from SimParams by simulator.params.pack)
# ---------------------------------------------------------------------------------------------
P_MASS = 0  # [kg]
P_IX = 1  # principal inertias [kg m^2] (Ixz = 0, CONTROL_SPEC 1)
P_IY = 2
P_IZ = 3
P_ARM = 4  # arm length l [m]
P_KF = 5  # thrust coefficient [N/(rad/s)^2]
P_KM = 6  # rotor drag-torque coefficient [N m/(rad/s)^2]
P_JR = 7  # rotor + propeller inertia about its axis [kg m^2]
P_RES = 8  # motor resistance [ohm]
P_IND = 9  # motor inductance L - M [H]
P_KE = 10  # back-EMF constant [V s/rad]
P_KT = 11  # torque constant [N m/A]
P_BETA = 12  # viscous friction [N m s/rad]
P_POLES = 13  # pole pairs P/2 [-]
P_ESC_KP = 14  # ESC speed-loop gain [V s/rad]
P_SERVO_TAU = 15  # [s]
P_SERVO_LIM = 16  # [rad]
P_G = 17  # gravity [m/s^2]
P_DRAG = 18  # linear drag coefficient [N/(m/s)]
P_GYRO = 19  # 1.0 = rotor gyroscopic torques on
P_WMAX = 20  # ESC command limit [rad/s]
P_CELLS = 21  # battery cells in series [-]
P_CAP_C = 22  # battery capacity [C] (A h * 3600)
P_BR0 = 23  # battery ohmic resistance [ohm]
P_BR1 = 24  # battery polarisation resistance [ohm]
P_BC1 = 25  # battery polarisation capacitance [F]
P_AVIONICS_A = 26  # constant avionics draw [A]
P_MODE = 27  # integrator: 0.0 = fast (exact current, RK3 rest), 1.0 = full RK4 reference
# reciprocals packed once (the step multiplies instead of dividing); pack() keeps them in sync
P_INV_MASS = 28  # 1 / mass [1/kg]
P_INV_IX = 29  # 1 / Ix [1/(kg m^2)]
P_INV_IY = 30
P_INV_IZ = 31
P_INV_JR = 32  # 1 / Jr
P_INV_SERVO_TAU = 33  # 1 / servo tau [1/s]
NP = 34

# ---------------------------------------------------------------------------------------------
# Output vector y (derived quantities the kernel computes for Truth and the sensors)
# ---------------------------------------------------------------------------------------------
Y_T0 = 0  # rotor thrusts [N] (effectiveness included)
Y_FSB_X = 3  # specific force, body FRD [m/s^2] (what an ideal accelerometer reads)
Y_FSB_Y = 4
Y_FSB_Z = 5
Y_VBATT = 6  # battery terminal voltage [V]
Y_IBATT = 7  # battery current [A]
Y_SOC = 8  # remaining charge 0..1
Y_VM0 = 9  # motor terminal voltages from the ESCs [V]
Y_EUL0 = 12  # ZYX Euler angles (phi, theta, psi) [rad]
Y_VB0 = 15  # velocity in body FRD [m/s]
Y_R00 = 18  # rotation matrix body -> NED, row-major (9)
NY = 27

MODE_FAST = 0.0
MODE_RK4 = 1.0

# Spin sense of each rotor seen from above: -1 = clockwise, +1 = counter-clockwise
# (CONTROL_SPEC 1: d1 = -1, d2 = d3 = +1). Geometry, not a tunable parameter.
SPIN_DIRECTIONS = (-1.0, 1.0, 1.0)
