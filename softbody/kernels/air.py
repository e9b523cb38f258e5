"""Aerodynamic force on one surface triangle, and the wind it feels.

A triangle of area A and unit normal n moving at v_rel (the mean of its corners' velocities
less the wind at its centroid) feels, with s = |v_rel|, v_n = v_rel . n and v_t = v_rel - v_n n,

    F = - q_d A s v_n n                           normal drag: |F| = q_d A s^2 sin(alpha)
        - q_l A s v_n (n - (v_n / s^2) v_rel)     lift: across v_rel, |F| = q_l A s^2 sin(alpha) cos(alpha)
        - q_t A |v_t| v_t                         tangential (skin) drag

with q = 1/2 rho C for the drag, lift and tangential coefficients C_d, C_l, C_t and alpha the
angle between v_rel and the triangle's plane.  Every term is the same for either winding of the
triangle (n and v_n flip together), so a sheet has no front and back.  A sheet falling flat at
speed v feels 1/2 rho C_d A v^2; a plate at angle of attack alpha in a wind U feels
1/2 rho C_d A U^2 sin(alpha) along its normal.  Each corner takes a third of F
(:mod:`.faces` gathers it).

The wind at x, t is ``wind`` plus the gust modes sum_k a_k sin(omega_k t - k_k . x + phi_k)
(:func:`softbody.builders.surface.gust_modes`), compiled in as constants: the same seed gives the
same bits.
"""
import taichi as ti

from ..runtime import real


def make_wind(loads):
    """ti.func ``wind(x, t) -> Vector(3)``: the scene's wind at position x and time t."""
    f = real()
    w0 = [float(c) for c in loads.wind]
    amp = [[float(c) for c in a] for a in loads.gust_amp]
    omega, phase = [float(c) for c in loads.gust_omega], [float(c) for c in loads.gust_phase]
    wave = [[float(c) for c in k] for k in loads.gust_k]
    travelling = bool(len(wave) and any(any(k) for k in wave))

    @ti.func
    def wind(x, t):
        w = ti.Vector([w0[0], w0[1], w0[2]], dt=f)
        for m in ti.static(range(len(amp))):
            arg = omega[m] * t + phase[m]
            if ti.static(travelling):
                arg -= wave[m][0] * x[0] + wave[m][1] * x[1] + wave[m][2] * x[2]
            w += ti.sin(arg) * ti.Vector([amp[m][0], amp[m][1], amp[m][2]], dt=f)
        return w

    return wind


def make_aero(lift: bool, tangential: bool):
    """ti.func ``aero(q, nrm, v) -> Vector(3)``: the force on a triangle with ``q`` = 1/2 rho (C_d, C_l,
    C_t), ``nrm`` = (b - a) x (c - a) (twice its area along its normal), moving at ``v`` relative to
    the air (module docstring); the lift and tangential terms are compiled only when some face has them."""

    @ti.func
    def aero(q, nrm, v):
        force = nrm * 0.0
        area2, s2 = nrm.norm(), v.norm_sqr()
        if area2 > 0 and s2 > 0:
            n = nrm / area2
            area, s, vn = 0.5 * area2, ti.sqrt(s2), v.dot(n)
            force = -(q[0] * area * s * vn) * n
            if ti.static(lift):
                force -= (q[1] * area * s * vn) * (n - (vn / s2) * v)
            if ti.static(tangential):
                vt = v - vn * n
                force -= (q[2] * area * vt.norm()) * vt
        return force

    return aero
