/* Stub core for the ATmega2560 layer's own tests (firmware/avr/stub_core.c): the layout of
 * cs_core_t for the stub. The real core's cs_core_impl.h lives in firmware/core/. */
#ifndef CS_CORE_IMPL_H
#define CS_CORE_IMPL_H

#include <stdint.h>

#include "cs_core.h"

#define CS_STUB_LINE 64
#define CS_STUB_OUT 128

struct cs_core {
    uint32_t build_id;
    char line[CS_STUB_LINE];
    uint8_t line_len;
    char out[CS_STUB_OUT];
    volatile uint8_t out_head, out_tail;
    /* shared with the tick (written under cli by the main loop) */
    volatile int16_t pwm[CS_FW_CABLES];
    volatile uint8_t enable;
    volatile uint16_t quiet_ticks; /* ticks since the last received line */
    volatile uint8_t timed_out;
    /* written by the tick, read under cli by the main loop */
    volatile int32_t counts[CS_FW_CABLES];
    volatile uint16_t adc[CS_FW_CABLES];
    volatile uint16_t enc_err[CS_FW_CABLES];
    volatile uint32_t ticks;
};

#endif /* CS_CORE_IMPL_H */
