/* One FMU's whole communication step in one call: set its inputs, their first derivatives,
 * step, read its outputs.  Each of the four is one FMI 2.0 call (fmi2SetReal,
 * fmi2SetRealInputDerivatives, fmi2DoStep, fmi2GetReal) through the function pointers fmpy
 * loaded; from Python each costs a ctypes call with its argument conversions, more than the
 * FMU's own work for a step.  Loaded by cosim/exchange.py (compiled by core/cbuild.py). */
#include <math.h>
#include <stddef.h>
#include <string.h>

/* The store's aerodynamic loads, computed here after each store step from its new outputs, for
 * the master (the sample's loads) and for the store's next inputs: physics/aero.py
 * AeroModel.loads on core/frames.py relative_wind_body, the same expressions in the same order
 * (IEEE double, no contraction into fused multiply-adds: core/cbuild.py compiles with
 * -ffp-contract=off), so the same bits; the
 * Python stays the reference and the fallback (tests/cosim/test_exchange_aero.py compares them
 * to the last bit).  Units and signs are those of the Python: Z m up in A, velocities m/s, rates
 * rad/s in b, forces N along b, moments N m about the CG, angles rad. */
typedef struct {
    double f0[6], c0[6]; /* per coefficient CX CY CZ Cl Cm Cn: freestream C0 + delta; scaled carriage increment */
    double CZa, Cma, CYb, Cnb, Clb, Cmq, Cnr, Clp; /* freestream derivatives, per rad */
    double S, d, dist, inv_dist; /* reference area m^2, length m; blend distance m and its inverse */
    int step; /* blend: 1 a step at dist, 0 linear to dist */
    double V_cos, V_sin, rho; /* V cos(alpha_A), V sin(alpha_A) (air velocity in A, m/s); air density kg/m^3 */
    int iy[11]; /* store output index of Z, vX, vY, vZ, q0, q1, q2, q3, p, q, r */
    int n_wire;
    int wire_u[14], wire_l[14]; /* store input index <- loads index, per aerodynamic input */
    double L[14], L_prev[14]; /* the loads (AeroModel.LOADS_FIELDS) at the last sample, and the one before */
    double h_prev; /* the last step taken, s */
} aero_t;

/* L_prev <- L; L <- the loads at the store outputs y. */
void aero_update(aero_t *a, const double *y)
{
    const int *i = a->iy;
    double Z = y[i[0]], vx = y[i[1]], vy = y[i[2]], vz = y[i[3]];
    double q0 = y[i[4]], q1 = y[i[5]], q2 = y[i[6]], q3 = y[i[7]], p = y[i[8]], q = y[i[9]], r = y[i[10]];
    double *L = a->L;
    memcpy(a->L_prev, L, sizeof a->L);
    /* relative_wind_body: minus the air velocity in A, A -> F, then R(q)^T */
    double xF = -(vx - a->V_cos), yF = vy, zF = -(vz - a->V_sin);
    double u = (q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3) * xF + 2 * (q1 * q2 + q0 * q3) * yF
               + 2 * (q1 * q3 - q0 * q2) * zF;
    double v = 2 * (q1 * q2 - q0 * q3) * xF + (q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3) * yF
               + 2 * (q2 * q3 + q0 * q1) * zF;
    double w = 2 * (q1 * q3 + q0 * q2) * xF + 2 * (q2 * q3 - q0 * q1) * yF
               + (q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3) * zF;
    /* incidence_angles */
    double V = sqrt(u * u + v * v + w * w);
    double alpha = atan2(w, u), beta = 0.0;
    if (V > 0) {
        /* Python's max(-1.0, min(1.0, v / V)): min keeps its first argument unless the second
         * is smaller, max likewise, so a NaN (an infinite velocity) becomes 1.0 there too */
        double m = v / V;
        m = (m < 1.0) ? m : 1.0;
        m = (m > -1.0) ? m : -1.0;
        beta = asin(m);
    }
    /* AeroModel.loads */
    double g;
    if (Z >= 0.0) g = 1.0;
    else if (a->step) g = (-Z < a->dist) ? 1.0 : 0.0;
    else {
        g = 1.0 + Z * a->inv_dist;
        if (g < 0.0) g = 0.0;
    }
    const double *f0 = a->f0, *c0 = a->c0;
    double k = V > 0.0 ? 0.5 * a->d / V : 0.0;
    double CX = f0[0] + g * c0[0];
    double CY = f0[1] + g * c0[1] + a->CYb * beta;
    double CZ = f0[2] + g * c0[2] + a->CZa * alpha;
    double Cl = f0[3] + g * c0[3] + a->Clb * beta + a->Clp * p * k;
    double Cm = f0[4] + g * c0[4] + a->Cma * alpha + a->Cmq * q * k;
    double Cn = f0[5] + g * c0[5] + a->Cnb * beta + a->Cnr * r * k;
    double qS = 0.5 * a->rho * V * V * a->S, qSd = qS * a->d;
    L[0] = -qS * CX; L[1] = qS * CY; L[2] = -qS * CZ;
    L[3] = qSd * Cl; L[4] = qSd * Cm; L[5] = qSd * Cn;
    L[6] = alpha; L[7] = beta;
    L[8] = CX; L[9] = CY; L[10] = CZ; L[11] = Cl; L[12] = Cm; L[13] = Cn;
}

typedef unsigned int vr_t;
typedef int (*set_real_t)(void *, const vr_t *, size_t, const double *);
typedef int (*set_der_t)(void *, const vr_t *, size_t, const int *, const double *);
typedef int (*do_step_t)(void *, double, double, int);
typedef int (*get_real_t)(void *, const vr_t *, size_t, double *);

typedef struct {
    void *comp;
    set_real_t set_real;
    set_der_t set_der;
    do_step_t do_step;
    get_real_t get_real;
    size_t n_in;
    const vr_t *vr_in;
    const double *u;
    const int *order; /* all 1: first derivatives, of the same variables as u */
    const double *du;
    size_t n_out;
    const vr_t *vr_out;
    double *y;
    int status; /* the fmi2Status of the failing call */
    double *rec; /* NULL, or a record of the outputs: one row of n_out per step, rec_cap rows */
    size_t rec_cap;
    size_t rec_n;
    aero_t *aero; /* NULL, or the store's loads: computed after each step, its inputs before */
} exchange_t;

/* 0 when every call returned fmi2OK or fmi2Warning; else the failing call (1 fmi2SetReal,
 * 2 fmi2SetRealInputDerivatives, 3 fmi2DoStep, 4 fmi2GetReal) with its status in x->status.
 * set_inputs: 0 none, 1 the values, 2 the values and their derivatives.  With a record, the
 * outputs are also copied into its next row (while it has rows).  With aero, its loads go into
 * their inputs first (with set_inputs 2, their backward difference over the last step as the
 * derivatives: the master's second-order hold), and the new outputs' loads are computed after. */
int exchange_step(exchange_t *x, double t, double h, int set_inputs)
{
    int st;
    aero_t *a = x->aero;
    if (a != NULL && set_inputs > 0) {
        double *u = (double *)x->u, *du = (double *)x->du;
        for (int j = 0; j < a->n_wire; j++) u[a->wire_u[j]] = a->L[a->wire_l[j]];
        if (set_inputs > 1) {
            double inv = 1.0 / a->h_prev;
            for (int j = 0; j < a->n_wire; j++) {
                int l = a->wire_l[j];
                du[a->wire_u[j]] = (a->L[l] - a->L_prev[l]) * inv;
            }
        }
    }
    if (set_inputs > 0 && x->n_in) {
        if ((st = x->set_real(x->comp, x->vr_in, x->n_in, x->u)) > 1) { x->status = st; return 1; }
        if (set_inputs > 1 && (st = x->set_der(x->comp, x->vr_in, x->n_in, x->order, x->du)) > 1) {
            x->status = st;
            return 2;
        }
    }
    if ((st = x->do_step(x->comp, t, h, 1)) > 1) { x->status = st; return 3; }
    if ((st = x->get_real(x->comp, x->vr_out, x->n_out, x->y)) > 1) { x->status = st; return 4; }
    if (x->rec != NULL && x->rec_n < x->rec_cap) {
        memcpy(x->rec + x->rec_n * x->n_out, x->y, x->n_out * sizeof(double));
        x->rec_n++;
    }
    if (a != NULL) {
        a->h_prev = h;
        aero_update(a, x->y);
    }
    return 0;
}

/* cosim/master.py's step loop for the common release (its steps 3 and 4 and the vent test, in
 * the same order with the same arithmetic), run for several communication steps per call;
 * cosim/master.py _run_chunked drives it and hands the observers the samples it recorded.  The
 * Python loop stays the reference and the path for other observers (tests compare the two):
 * a change to master._run_python's steps, its vent test or observers.BlowUpGuard is made here too.
 * Indices: ej_u/ej_src/ej_rate: ejector input <- store output value / its rate; pist_u/pist_imp:
 * store piston input <- the ejector's impulse output whose increase over the step, divided by
 * it, is the mean force; iy_X/iy_Y/iy_Z: the store position outputs (the blow-up guard). */
typedef struct {
    exchange_t *st, *ej;
    int n_ej_in, ej_u[4], ej_src[4], ej_rate[4];
    int n_pist, pist_u[4], pist_imp[4];
    double impulse_prev[4], forces[4];
    int i_F_fwd, i_F_aft, iy_X, iy_Y, iy_Z;
    double h, h_stroke, h_free, t_end, t;
    int stroking, ejector_on, ej_mode, st_interp, has_prev, n_steps;
    double *times; /* per sample (index n_steps), rec_cap rows */
    unsigned char *strokes; /* per sample: a piston still pushing */
    size_t cap;
    int fail; /* 0, or 1 the ejector's exchange failed, 2 the store's: its code in fail_code */
    int fail_code;
    int blowup; /* the last sample is one BlowUpGuard refuses */
} loop_t;

/* Up to max_steps steps from the current sample.  Returns early, after the step that made it,
 * at t_end, at a sample the blow-up guard refuses, when the pistons have vented (stop_on_vent),
 * or before a failing FMU call's step is counted (fail set).  Returns the steps taken. */
int loop_steps(loop_t *L, int max_steps, int stop_on_vent)
{
    int k;
    for (k = 0; k < max_steps; k++) {
        if (L->t >= L->t_end - 1e-12 || (size_t)L->n_steps + 1 >= L->cap) break;
        double rest = L->t_end - L->t;
        double h = (rest < L->h) ? rest : L->h; /* Python's min(h, t_end - t) */
        L->h = h;
        const double *y = L->st->y;
        if (L->stroking) {
            double *u = (double *)L->ej->u, *du = (double *)L->ej->du;
            for (int i = 0; i < L->n_ej_in; i++) {
                u[L->ej_u[i]] = y[L->ej_src[i]];
                du[L->ej_u[i]] = y[L->ej_rate[i]];
            }
            int f = exchange_step(L->ej, L->t, h, L->ej_mode);
            if (f) { L->fail = 1; L->fail_code = f; return k; }
            for (int i = 0; i < L->n_pist; i++) {
                double ek = L->ejector_on ? L->ej->y[L->pist_imp[i]] : 0.0;
                L->forces[i] = (ek - L->impulse_prev[i]) / h;
                L->impulse_prev[i] = ek;
            }
        }
        double *su = (double *)L->st->u;
        for (int i = 0; i < L->n_pist; i++) su[L->pist_u[i]] = L->forces[i];
        int f = exchange_step(L->st, L->t, h, (L->has_prev && L->st_interp) ? 2 : 1);
        if (f) { L->fail = 2; L->fail_code = f; return k; }
        L->has_prev = 1;
        L->t += h;
        L->n_steps++;
        int vented = 0;
        if (L->stroking && L->t > 2 * L->h_stroke) {
            double Ff = L->ejector_on ? L->ej->y[L->i_F_fwd] : 0.0, Fa = L->ejector_on ? L->ej->y[L->i_F_aft] : 0.0;
            int any = 0;
            for (int i = 0; i < L->n_pist; i++) any |= (L->forces[i] != 0.0);
            if (Ff == 0.0 && Fa == 0.0 && !any) {
                L->stroking = 0;
                L->h = L->h_free;
                for (int i = 0; i < L->n_pist; i++) L->forces[i] = 0.0;
                vented = 1;
            }
        }
        L->times[L->n_steps] = L->t;
        L->strokes[L->n_steps] = (unsigned char)L->stroking;
        const double *z = L->st->y;
        double X = z[L->iy_X], Y = z[L->iy_Y], Z = z[L->iy_Z];
        if (!(isfinite(X) && isfinite(Z) && fabs(X) + fabs(Y) + fabs(Z) < 1e4)) { L->blowup = 1; return k + 1; }
        if (vented && stop_on_vent) return k + 1;
    }
    return k;
}
