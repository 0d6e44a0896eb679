#include "acc.h"

/* Speed mode: first-order approach to the set speed [1/s]. */
#define K_SPEED 0.4
/* Gap mode: spacing-error gain [1/s^2] and relative-speed gain [1/s]. */
#define K_GAP 0.23
#define K_REL 0.6
/* Standstill distance added to the time gap [m]. */
#define D_STANDSTILL 5.0

static double clamp(double a, double lo, double hi)
{
    if (a < lo)
        return lo;
    if (a > hi)
        return hi;
    return a;
}

/* x - x is 0 for finite x and NaN for NaN and infinities. */
static int finite(double x)
{
    double d = x - x;
    return d == d;
}

double acc_step(double v_ego, double v_lead, double gap, double v_set, double t_gap)
{
    double a_speed, a_gap, a;

    if (!finite(v_ego) || !finite(v_lead) || !finite(gap) || !finite(v_set) || !finite(t_gap))
        return ACC_A_MIN;

    /* Speed control toward the set speed. */
    a_speed = K_SPEED * (v_set - v_ego);

    /* Gap control toward the desired distance d0 + t_gap * v_ego,
     * damped by the relative speed. */
    a_gap = K_GAP * (gap - (D_STANDSTILL + t_gap * v_ego)) + K_REL * (v_lead - v_ego);

    /* The more cautious of both modes governs. */
    a = a_speed < a_gap ? a_speed : a_gap;
    return clamp(a, ACC_A_MIN, ACC_A_MAX);
}
