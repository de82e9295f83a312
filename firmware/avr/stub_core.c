/* Stub core: a trivial implementation of cs_core.h for testing the ATmega2560 layer alone.
 *
 * Not the project's protocol: ASCII lines, so the layer's tests do not depend on the real
 * core. Commands (one per line, '\n'-terminated):
 *   I                 -> "ID <build id, 8 hex digits>"
 *   P e p1 p2 p3 p4   -> "OK": enable e (0/1) and the four signed PWM levels
 *   S                 -> "S c1 c2 c3 c4 a1 a2 a3 a4 e1 e2 e3 e4 ticks": counts, ADC, encoder
 *                        errors since boot, control ticks since boot
 *   anything else     -> "ERR"
 * Heartbeat: any line counts; after CS_STUB_HEARTBEAT_MS without one, the outputs are disabled
 * (enable = 0) until the next P command.
 */
#include <avr/interrupt.h>
#include <stdlib.h>

#include "cs_core.h"
#include "cs_core_impl.h"
#include "hal.h"

#ifndef CS_STUB_HEARTBEAT_MS
#define CS_STUB_HEARTBEAT_MS 100
#endif
#define HEARTBEAT_TICKS ((uint16_t)((uint32_t)CS_STUB_HEARTBEAT_MS * CS_TICK_HZ / 1000UL))

static void put_char(cs_core_t *c, char ch)
{
    uint8_t n = (uint8_t)((c->out_head + 1u) % CS_STUB_OUT);
    if (n == c->out_tail)
        return; /* full: drop */
    c->out[c->out_head] = ch;
    c->out_head = n;
}

static void put_str(cs_core_t *c, const char *s)
{
    while (*s)
        put_char(c, *s++);
}

static void put_long(cs_core_t *c, long v)
{
    char tmp[12];
    ltoa(v, tmp, 10);
    put_str(c, tmp);
    put_char(c, ' ');
}

static void handle_line(cs_core_t *c);

void cs_core_init(cs_core_t *c, uint32_t build_id)
{
    uint8_t k;
    c->build_id = build_id;
    c->line_len = 0;
    c->out_head = c->out_tail = 0;
    c->enable = 0;
    c->quiet_ticks = 0;
    c->timed_out = 0;
    c->ticks = 0;
    for (k = 0; k < CS_FW_CABLES; ++k) {
        c->pwm[k] = 0;
        c->counts[k] = 0;
        c->adc[k] = 0;
        c->enc_err[k] = 0;
    }
}

void cs_core_rx(cs_core_t *c, const uint8_t *bytes, size_t n)
{
    size_t i;
    for (i = 0; i < n; ++i) {
        char ch = (char)bytes[i];
        if (ch == '\n') {
            c->line[c->line_len] = 0;
            handle_line(c);
        } else if (c->line_len < CS_STUB_LINE - 1) {
            c->line[c->line_len++] = ch;
        }
    }
}

static void handle_line(cs_core_t *c)
{
    char *p;
    uint8_t k;
    cli();
    c->quiet_ticks = 0;
    sei();
    p = c->line;
    if (p[0] == 'I' && p[1] == 0) {
        char tmp[12];
        put_str(c, "ID ");
        ultoa(c->build_id, tmp, 16);
        put_str(c, tmp);
        put_char(c, '\n');
    } else if (p[0] == 'P') {
        int16_t v[CS_FW_CABLES];
        long e = strtol(p + 1, &p, 10);
        for (k = 0; k < CS_FW_CABLES; ++k)
            v[k] = (int16_t)strtol(p, &p, 10);
        cli();
        for (k = 0; k < CS_FW_CABLES; ++k)
            c->pwm[k] = v[k];
        c->enable = e ? 1 : 0;
        c->timed_out = 0;
        sei();
        put_str(c, "OK\n");
    } else if (p[0] == 'S' && p[1] == 0) {
        int32_t cnt[CS_FW_CABLES];
        uint16_t adc[CS_FW_CABLES], err[CS_FW_CABLES];
        uint32_t t;
        for (k = 0; k < CS_FW_CABLES; ++k) {
            cli(); /* short sections: the encoder interrupts' latency budget is ~150 cycles */
            cnt[k] = c->counts[k];
            adc[k] = c->adc[k];
            err[k] = c->enc_err[k];
            sei();
        }
        cli();
        t = c->ticks;
        sei();
        put_str(c, "S ");
        for (k = 0; k < CS_FW_CABLES; ++k)
            put_long(c, cnt[k]);
        for (k = 0; k < CS_FW_CABLES; ++k)
            put_long(c, adc[k]);
        for (k = 0; k < CS_FW_CABLES; ++k)
            put_long(c, err[k]);
        put_long(c, (long)t);
        put_char(c, '\n');
    } else {
        put_str(c, "ERR\n");
    }
    c->line_len = 0;
}

uint8_t cs_core_poll(cs_core_t *c)
{
    (void)c; /* the stub answers from cs_core_rx */
    return 0;
}

size_t cs_core_tx(cs_core_t *c, uint8_t *buf, size_t max)
{
    size_t n = 0;
    while (n < max && c->out_tail != c->out_head) {
        buf[n++] = (uint8_t)c->out[c->out_tail];
        c->out_tail = (uint8_t)((c->out_tail + 1u) % CS_STUB_OUT);
    }
    return n;
}

void cs_core_tick(cs_core_t *c, const cs_inputs_t *in, cs_outputs_t *out)
{
    uint8_t k;
    c->ticks++;
    for (k = 0; k < CS_FW_CABLES; ++k) {
        c->counts[k] = in->counts[k];
        c->adc[k] = in->adc[k];
        c->enc_err[k] = (uint16_t)(c->enc_err[k] + in->encoder_error[k]);
    }
    if (c->quiet_ticks < 0xFFFFu)
        c->quiet_ticks++;
    if (c->quiet_ticks > HEARTBEAT_TICKS && c->enable) {
        c->enable = 0;
        c->timed_out = 1;
    }
    out->enable = c->enable;
    for (k = 0; k < CS_FW_CABLES; ++k)
        out->pwm[k] = c->pwm[k];
}

uint16_t cs_core_rate_hz(const cs_core_t *c)
{
    (void)c;
    return 0; /* the stub core has no configuration: the boot rate stays */
}

void cs_core_set_layer_status(cs_core_t *c, uint8_t reset_cause, uint32_t uart_overruns,
                              uint32_t uart_framing, uint32_t uart_rx_full,
                              uint32_t tick_late, uint16_t tick_peak_us)
{
    (void)c;
    (void)reset_cause;
    (void)uart_overruns;
    (void)uart_framing;
    (void)uart_rx_full;
    (void)tick_late;
    (void)tick_peak_us;
}
