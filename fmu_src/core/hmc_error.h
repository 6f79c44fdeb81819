/*
 * hmc_error.h -- return codes shared by every part of the C core (public; included by
 * hmc_core.h and hmc_schedule.h). Each function of the core returns one of these (HMC_OK = 0)
 * and, where it is given a message buffer, says which parameter was wrong, the expected range
 * and the value given.
 */
#ifndef HMC_ERROR_H
#define HMC_ERROR_H

#define HMC_OK 0
#define HMC_ERR_PARAM (-1)   /* a configuration parameter is out of range (message says which) */
#define HMC_ERR_INPUT (-2)   /* a step input is NaN/inf or has a bad length (message says which) */
#define HMC_ERR_NUMERIC (-3) /* a non-finite intermediate result (extreme inputs); no output written */
#define HMC_ERR_STATE (-4)   /* NULL pointer or uninitialised controller */

#endif /* HMC_ERROR_H */
