/* Tire model helpers evaluated once per parameter set. */
#include "vm_tire.h"

double vm_mf_peak(double c, double e) {
    const double target = tan(1.5707963267948966 / c);
    double lo = 0.0, hi = 1.0;
    /* u - E (u - atan u) is increasing for E < 1: bracket, then bisect. */
    while (hi - e * (hi - atan(hi)) < target && hi < 1e6) {
        hi *= 2.0;
    }
    for (int i = 0; i < 200; ++i) {
        const double mid = 0.5 * (lo + hi);
        if (mid - e * (mid - atan(mid)) < target) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    return 0.5 * (lo + hi);
}
