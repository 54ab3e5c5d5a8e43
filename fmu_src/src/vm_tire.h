/* Tire model: Magic Formula per direction with combined slip by the normalized-slip method.
 *
 * Pure slip: F = D sin(C atan(B x - E (B x - atan(B x)))). The peak friction D = mu_road *
 * d * Fz * (1 + load_sensitivity * dFz) falls with load; the slip stiffness B C D does not
 * depend on the road friction (B is divided by mu_road), as in Pacejka's MF with lambda_mu.
 * Combined slip: each slip is normalized by its peak slip; the resultant normalized slip s
 * enters each direction's pure curve and is shared out in the ratio of the normalized slips,
 * so the force at the peak lies on a friction ellipse and pure slip gives the pure curve.
 */
#ifndef VM_TIRE_H
#define VM_TIRE_H

#include <math.h>

/* Shape function g(u) = sin(C atan(u - E (u - atan u))); odd in u. */
static inline double vm_mf_shape(double u, double c, double e) {
    const double v = e == 0.0 ? u : u - e * (u - atan(u));
    return sin(c * atan(v));
}

#if defined(__GNUC__)
#pragma GCC visibility push(hidden)
#endif
/* Abscissa u of the shape function's peak: C atan(u - E (u - atan u)) = pi/2 (C > 1, E < 1). */
double vm_mf_peak(double c, double e);
#if defined(__GNUC__)
#pragma GCC visibility pop
#endif

typedef struct {
    double fx, fy;  /* tire-frame forces, N */
    double kx_sec;  /* secant longitudinal stiffness Fx / kappa, N per unit slip */
} VmTireForce;

/* Combined-slip forces of one tire. d_x, d_y: peak forces (N) at this load and friction;
 * b_x, b_y: B at this friction; x_pk_*: peak abscissae; c_*, e_*: shape factors. */
static inline VmTireForce vm_tire_forces(double kappa, double alpha, double d_x, double b_x,
                                         double c_x, double e_x, double x_pk_x, double d_y,
                                         double b_y, double c_y, double e_y, double x_pk_y) {
    VmTireForce f;
    const double sx = kappa * b_x / x_pk_x;
    const double sy = alpha * b_y / x_pk_y;
    const double s = sqrt(sx * sx + sy * sy);
    const double gx = s > 1e-12 ? vm_mf_shape(x_pk_x * s, c_x, e_x) / s : c_x * x_pk_x;
    f.fx = d_x * gx * sx;
    if (sy == 0.0) {
        /* No lateral slip (straight running): gy > 0 and finite, so d_y * gy * sy is the same
         * signed zero as d_y * sy; the lateral curve is not evaluated. */
        f.fy = d_y * sy;
    } else {
        const double gy = s > 1e-12 ? vm_mf_shape(x_pk_y * s, c_y, e_y) / s : c_y * x_pk_y;
        f.fy = d_y * gy * sy;
    }
    f.kx_sec = d_x * gx * b_x / x_pk_x;
    return f;
}

#endif
