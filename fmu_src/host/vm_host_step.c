/* One communication step of an FMI 2.0 Co-Simulation FMU in one call, for a host that pays per
 * call (Python's ctypes): fmi2SetReal of the inputs, fmi2DoStep, fmi2GetReal of the outputs,
 * through the FMU's own exported functions, so the FMI path is the one that runs. Not part of
 * the FMU; it calls only the function pointers it is given.
 */
#include <stddef.h>

#if defined(_WIN32)
#define VM_HOST_EXPORT __declspec(dllexport)
#else
#define VM_HOST_EXPORT __attribute__((visibility("default")))
#endif

typedef int (*VmSetReal)(void *, const unsigned int *, size_t, const double *);
typedef int (*VmDoStep)(void *, double, double, int);
typedef int (*VmGetReal)(void *, const unsigned int *, size_t, double *);

/* What one step needs; the host fills it once and updates t and h (and the inputs) per step. */
typedef struct {
    VmSetReal set_real;
    VmDoStep do_step;
    VmGetReal get_real;
    void *component;
    const unsigned int *in_vr;
    size_t n_in;
    const double *in;
    const unsigned int *out_vr;
    size_t n_out;
    double *out;
    double t, h;
} VmHostStep;

/* 0 when every call answered fmi2OK or fmi2Warning; else 1, 2 or 3 for the first of SetReal,
 * DoStep and GetReal that answered worse (the later calls are not made). */
VM_HOST_EXPORT int vm_host_step(const VmHostStep *s) {
    if (s->set_real(s->component, s->in_vr, s->n_in, s->in) > 1) {
        return 1;
    }
    if (s->do_step(s->component, s->t, s->h, 1) > 1) {
        return 2;
    }
    if (s->get_real(s->component, s->out_vr, s->n_out, s->out) > 1) {
        return 3;
    }
    return 0;
}
