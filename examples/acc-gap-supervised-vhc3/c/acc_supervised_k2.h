/*
 * The conventional ACC of examples/acc-gap behind the generated runtime
 * supervisor of vhc3 (car), whose actuators apply a command two cycles after
 * it is issued (docs/supervisor.md).
 */
#ifndef ACC_SUPERVISED_K2_H
#define ACC_SUPERVISED_K2_H

/*
 * Commanded acceleration [m/s^2] for ego speed v_ego [m/s], lead speed
 * v_lead [m/s], gap [m], set speed v_set [m/s], time gap t_gap [s]; `prev1`
 * and `prev2` are the commands this function returned one and two cycles ago
 * (`prev2` is the one the actuators apply now).
 */
double acc_supervised_k2_step(double v_ego, double v_lead, double gap, double v_set, double t_gap,
                              double prev1, double prev2);

#endif
