/* cablescaffold firmware: the host build's glue (loaded by Python as cablescaffold._fwcore).
 * The core is compiled unchanged; Python allocates cs_core_t (ffi.new) and calls the five
 * functions of cs_core.h, plus the internal ones of cs_internal.h for unit tests. */
#ifndef CS_HOST_H
#define CS_HOST_H

#include "cs_internal.h"

size_t cs_host_core_size(void);

#endif /* CS_HOST_H */
