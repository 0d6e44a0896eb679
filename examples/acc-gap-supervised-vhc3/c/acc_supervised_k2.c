#include "acc_supervised_k2.h"
#include "acc.h"
#include "sup_vhc3_car.h"

double acc_supervised_k2_step(double v_ego, double v_lead, double gap, double v_set, double t_gap,
                              double prev1, double prev2)
{
    double z[SUP_VHC3_CAR_N];
    double proposed = acc_step(v_ego, v_lead, gap, v_set, t_gap);
    z[0] = v_ego;
    z[1] = v_lead;
    z[2] = gap;
    z[3] = prev1;
    z[4] = prev2;
    return sup_vhc3_car_filter(z, proposed);
}
