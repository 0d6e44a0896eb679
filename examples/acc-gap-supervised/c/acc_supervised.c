#include "acc_supervised.h"
#include "acc.h"

/* One generated supervisor per vehicle: the build for a VHC selects its own
 * on PORTCHECK_VHC_<name>, which cargo portcheck defines for each job and the
 * crate's build defines for PORTCHECK_VHC=<name> cargo build. */
#if defined(PORTCHECK_VHC_vhc2)
#include "sup_vhc2_car.h"
#define SUP_N SUP_VHC2_CAR_N
#define SUP_FILTER sup_vhc2_car_filter
#else
#include "sup_vhc1_car.h"
#define SUP_N SUP_VHC1_CAR_N
#define SUP_FILTER sup_vhc1_car_filter
#endif

double acc_supervised_step(double v_ego, double v_lead, double gap, double v_set, double t_gap,
                           double prev)
{
    double z[SUP_N];
    double proposed = acc_step(v_ego, v_lead, gap, v_set, t_gap);
    z[0] = v_ego;
    z[1] = v_lead;
    z[2] = gap;
    z[3] = prev;
    return SUP_FILTER(z, proposed);
}
