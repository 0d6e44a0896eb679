/*
 * The conventional ACC of examples/acc-gap behind the generated runtime
 * supervisor of vhc1 (car): the supervisor clamps the ACC's command into the
 * admissible interval of vhc1's safe set (docs/supervisor.md).
 */
#ifndef ACC_SUPERVISED_H
#define ACC_SUPERVISED_H

/*
 * Commanded acceleration [m/s^2] for ego speed v_ego [m/s], lead speed
 * v_lead [m/s], gap [m], set speed v_set [m/s], time gap t_gap [s] and
 * `prev`, the command this function returned in the previous cycle (the one
 * the actuators of vhc1 apply now: delay 1 cycle).
 */
double acc_supervised_step(double v_ego, double v_lead, double gap, double v_set, double t_gap,
                           double prev);

#endif
