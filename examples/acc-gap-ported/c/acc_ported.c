#include "acc_ported.h"
#include "acc.h"
#include "sup_vhc1_car.h"

/* The same build on every vehicle: vhc1's filter, whatever the VHC. */
double acc_ported_step(double v_ego, double v_lead, double gap, double v_set, double t_gap,
                       double prev)
{
    double z[SUP_VHC1_CAR_N];
    double proposed = acc_step(v_ego, v_lead, gap, v_set, t_gap);
    z[0] = v_ego;
    z[1] = v_lead;
    z[2] = gap;
    z[3] = prev;
    return sup_vhc1_car_filter(z, proposed);
}
