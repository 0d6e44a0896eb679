/*
 * The conventional ACC of examples/acc-gap behind the generated runtime
 * supervisor of vhc1 (car), built once and shipped unchanged to every VHC:
 * the portability question of the case study (docs/benchmarks.md).
 */
#ifndef ACC_PORTED_H
#define ACC_PORTED_H

/*
 * Commanded acceleration [m/s^2] for ego speed v_ego [m/s], lead speed
 * v_lead [m/s], gap [m], set speed v_set [m/s], time gap t_gap [s] and
 * `prev`, the command this function returned in the previous cycle.
 */
double acc_ported_step(double v_ego, double v_lead, double gap, double v_set, double t_gap,
                       double prev);

#endif
