/* cablescaffold firmware: host build glue (see cs_host.h). */
#include "cs_host.h"

size_t cs_host_core_size(void)
{
    return sizeof(cs_core_t);
}
