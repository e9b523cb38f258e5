"""Column and slot layouts shared by the rigid kernels (world, broad phase, step set-up)."""

#: slots of the world's ``settings`` field: Baumgarte rate beta, slop, restitution threshold, gravity (3, from
#: GRAVITY), warm-start factors (all impulses, then friction)
#: sleeping's time and speed (rigid/sleep.py), the sweeps' tolerance (m/s²; world._solve_func) and the distance
#: within which a box pair keeps its manifold (m; broad._kept_funcs); the soft step's contact hertz, damping ratio
#: and push-out speed (rigid/soft.py)
BETA, SLOP, THRESHOLD, GRAVITY, WARM, WARM_T, SLEEP_TIME, SLEEP_SPEED, TOLERANCE, REUSE = 0, 1, 2, 3, 6, 7, 8, 9, 10, 11
SOFT_HERTZ, SOFT_ZETA, PUSH_SPEED = 12, 13, 14
N_SETTINGS = 15
#: columns of a kept manifold's contact (c_man, o_man; broad._kept_funcs): its point on a's surface in a's frame
#: (3), on b's in b's (3), the normal in a's frame (3), and b's centre (3) and rotation (9) in a's frame when made
MANIFOLD_COLUMNS = 21
#: columns of a contact row (c_in, written by broad.make_generate): point (3), normal (3), depth, restitution,
#: friction, surface velocity (3)
C_POINT, C_NORMAL, C_DEPTH, C_RESTITUTION, C_FRICTION, C_SURFACE_V = 0, 3, 6, 7, 8, 9
CONTACT_COLUMNS = 12
#: the least cosine between the normals of a contact and last step's one it takes over without a key match
MATCH_COS = 0.9
#: slots of the world's ``counts`` field (i32): the true sizes that the kernels read at run time (their fields are
#: bucketed, world.RigidWorld): bodies, collider-body pairs, the contact capacity, the broad phase's hash table size
N_BODIES, N_COL_PAIRS, CAPACITY, TABLE = 0, 1, 2, 3
N_COUNTS = 4
#: columns of the state snapshot the step kernel writes: x (3), q (4), v (3), w (3), R (9, row major)
S_X, S_Q, S_V, S_W, S_R = 0, 3, 7, 10, 13
STATE_COLUMNS = 22
#: the most contacts one pair gives (the narrow phase, rigid/narrow.py)
MAX_POINTS = 4
