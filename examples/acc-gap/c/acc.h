/*
 * Conventional adaptive cruise control: constant-time-gap law with speed
 * mode, as production ACCs implement it (ISO 15622 style).
 *
 * One call per control cycle; pure function of its inputs (no state, no
 * allocation, no loops). Units are SI: m/s, m, s, m/s^2.
 */
#ifndef ACC_GAP_ACC_H
#define ACC_GAP_ACC_H

/* Fixed comfort/actuator range of the commanded acceleration [m/s^2]
 * (ISO 15622 limits for full-range ACC above 20 m/s). */
#define ACC_A_MIN (-3.5)
#define ACC_A_MAX (2.0)

/*
 * Commanded acceleration [m/s^2] for ego speed v_ego [m/s], lead speed
 * v_lead [m/s], gap gap [m] to the lead, driver set speed v_set [m/s] and
 * driver time gap t_gap [s]. Always within [ACC_A_MIN, ACC_A_MAX]; a
 * non-finite input gives ACC_A_MIN (brake).
 */
double acc_step(double v_ego, double v_lead, double gap, double v_set, double t_gap);

#endif
