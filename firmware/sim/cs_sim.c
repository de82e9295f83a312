/* cs_sim: a deterministic simavr harness for the cablescaffold ATmega2560 firmware.
 *
 * Runs the firmware lock-stepped (no pty, no wall clock: simavr's sleep handler is a no-op) and
 * plays a script of timed actions against it; prints what it observed, one event per line.
 * Besides the DESIGN's simavr 1.6 workarounds (sleep handler, level-triggered INT storm, UART
 * stdio flag) it models one thing simavr leaves out: writing a one to an EIFR bit clears that
 * external interrupt (the firmware's encoder handler relies on it, as the datasheet allows).
 *
 *   cs_sim [--profile] [--hist VEC] [--stop-on-reset] [--pwm-poll CYCLES] FIRMWARE.elf
 *          [SCRIPT|-]
 *
 * Script (stdin when SCRIPT is absent or "-"): one action per line, '#' starts a comment.
 *   TIME send HEX...        bytes to the firmware's RX0, back to back at the line rate (11 bit
 *                           times per byte, as simavr's UART); queued after earlier sends
 *   TIME text WORDS...      the rest of the line as ASCII, plus '\n'
 *   TIME enc K RATE N       encoder K (0..3): N pulses (sign: + = A leads B = cord wound in)
 *                           at RATE pulses/s (4 quadrature transitions per pulse)
 *   TIME encpin K A|B|AB L  drive encoder K's A, B or both pins to level L (0/1) at once
 *   TIME adc K MV           ADC channel K (0..3) to MV millivolts
 *   TIME pwm                print the PWM state now
 *   TIME peek ADDR LEN      print LEN bytes of data memory from ADDR (0x.. or decimal)
 *   TIME end                stop (the last line printed is "end CYCLE")
 * TIME is a number with a unit: c (cycles), us, ms or s; times must not decrease.
 *
 * Output lines (CYCLE is the simulated CPU cycle, 16 per microsecond):
 *   tx CYCLE HEX            one byte the firmware sent on TX0
 *   pwm CYCLE L0 .. L7      the 8 PWM channels when any changes (polled every --pwm-poll
 *                           cycles, default 256) or on "pwm": OCR value when the compare output
 *                           drives the pin (non-inverting), 0 when the pin is an output held low,
 *                           Z when it is an input, H when held high, I for another COM mode
 *   peek CYCLE ADDR HEX...  memory
 *   reset CYCLE MCUSR       the firmware was reset (e.g. by its watchdog: MCUSR bit 3)
 *   drop CYCLE HEX          a byte sent while the receiver was off (lost, as on hardware)
 *   merged CYCLE K          a rising edge of encoder K arrived before the previous was serviced
 *   end CYCLE
 * With --profile, at the end:
 *   isr VEC count N max_incl C max_excl C mean_excl C [max_latency C]
 *   stack min_sp 0xADDR
 *   cli max CYCLES pc 0xADDR   the longest stretch with interrupts disabled after boot (the
 *                              first sei), handlers included, and where it began
 * With --hist VEC (implies --profile): the cycles spent at each program address while the
 * handler of vector VEC runs its own code (nested handlers excluded); VEC 0: the main loop (no
 * handler running; a sleep's cycles go to the address after the sleep instruction):
 *   hist 0xBYTEADDR CYCLES
 * With --runs VEC (implies --profile): every run of vector VEC's handler as it returns:
 *   run CYCLE_ENTRY INCL EXCL   (cycles, nested handlers included / excluded)
 */
#include <inttypes.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <avr_adc.h>
#include <avr_extint.h>
#include <avr_ioport.h>
#include <avr_uart.h>
#include <sim_avr.h>
#include <sim_elf.h>
#include <sim_interrupts.h>
#include <sim_io.h>
#include <sim_irq.h>

#include "mega2560_map.h"
#include "simavr_fixes.h"

#define NENC 4
#define NADC 4
#define NVEC 57
#define MAX_ACTIONS 100000
#define MAX_DEPTH 16

typedef enum { A_SEND, A_ENC, A_ENCPIN, A_ADC, A_PWM, A_PEEK, A_END } kind_t;
typedef struct {
    uint64_t at;
    kind_t kind;
    int k;
    long v1, v2;
    uint8_t *bytes;
    size_t nbytes;
} action_t;

static avr_t *avr;
static action_t *actions;
static size_t nactions, next_action;
static int done;

/* UART line to the firmware */
static uint8_t *txq; /* bytes waiting to go onto the line */
static size_t txq_len, txq_head, txq_cap;
static uint64_t line_free_at;
static avr_irq_t *uart_in;

/* encoders */
typedef struct {
    int active;
    uint64_t start;
    double quarter;   /* cycles per quadrature transition */
    long steps_total; /* transitions to make */
    long steps_done;
    int dir;          /* +1: A leads B */
    int phase;        /* 0..3 : (A,B) = 00, 10, 11, 01 */
    int a, b;
    uint64_t pending_since; /* rising edge of A not yet serviced (0 = none) */
    int pending;
} enc_t;
static enc_t enc[NENC];
static avr_irq_t *enc_a_irq[NENC], *enc_b_irq[NENC];
static avr_irq_t *adc_irq[NADC];
static uint32_t adc_mv[NADC];

/* PWM */
static uint64_t pwm_poll = 256, pwm_next;
static char pwm_last[8][8];

/* profile */
static int profile;
typedef struct {
    uint64_t count, max_incl, max_excl, sum_excl, max_lat;
} vstat_t;
static vstat_t vs[NVEC];
typedef struct {
    int vec;
    uint16_t sp;
    uint64_t entry, nested;
    uint32_t ret; /* byte address the handler returns to (the PC pushed at entry) */
} frame_t;
static frame_t stack_[MAX_DEPTH];
static int depth;
static uint16_t min_sp = 0xFFFF;
static int cli_on;             /* interrupts disabled: since cli_start, first seen at cli_pc */
static int booted;             /* interrupts have been enabled once since the last reset */
static uint64_t cli_start, cli_max;
static uint32_t cli_pc, cli_max_pc;
static int hist_vec;          /* --hist VEC: cycles per PC while VEC's handler runs itself */
static int runs_vec;          /* --runs VEC: print every run of VEC's handler */
static uint64_t *hist;        /* indexed by word address */
static uint32_t hist_pc;
static uint64_t hist_cyc;

static int reset_seen;
static int stop_on_reset;
static void (*orig_reset)(avr_t *);

static void die(const char *msg, const char *arg)
{
    fprintf(stderr, "cs_sim: %s%s%s\n", msg, arg ? ": " : "", arg ? arg : "");
    exit(2);
}

static uint64_t parse_time(const char *s, unsigned long line)
{
    char *end;
    double v = strtod(s, &end);
    double f;
    if (end == s || v < 0) {
        fprintf(stderr, "cs_sim: line %lu: bad time '%s'\n", line, s);
        exit(2);
    }
    if (!strcmp(end, "c"))
        f = 1;
    else if (!strcmp(end, "us"))
        f = 16.0;
    else if (!strcmp(end, "ms"))
        f = 16000.0;
    else if (!strcmp(end, "s"))
        f = 16e6;
    else {
        fprintf(stderr, "cs_sim: line %lu: time '%s' needs a unit (c, us, ms, s)\n", line, s);
        exit(2);
    }
    return (uint64_t)(v * f + 0.5);
}

static char *arg(char **save, unsigned long line)
{
    char *t = strtok_r(NULL, " \t\r\n", save);
    if (!t) {
        fprintf(stderr, "cs_sim: line %lu: missing argument\n", line);
        exit(2);
    }
    return t;
}

static void load_script(FILE *f)
{
    char buf[65536];
    unsigned long line = 0;
    uint64_t last = 0;
    actions = calloc(MAX_ACTIONS, sizeof *actions);
    while (fgets(buf, sizeof buf, f)) {
        char *p, *tok, *save = NULL;
        action_t a;
        ++line;
        if ((p = strchr(buf, '#')))
            *p = 0;
        tok = strtok_r(buf, " \t\r\n", &save);
        if (!tok)
            continue;
        if (nactions == MAX_ACTIONS)
            die("too many actions", NULL);
        memset(&a, 0, sizeof a);
        a.at = parse_time(tok, line);
        if (a.at < last) {
            fprintf(stderr, "cs_sim: line %lu: time goes backwards\n", line);
            exit(2);
        }
        last = a.at;
        tok = strtok_r(NULL, " \t\r\n", &save);
        if (!tok) {
            fprintf(stderr, "cs_sim: line %lu: no action\n", line);
            exit(2);
        }
        if (!strcmp(tok, "send")) {
            a.kind = A_SEND;
            a.bytes = malloc(strlen(save ? save : "") / 2 + 1);
            while ((tok = strtok_r(NULL, " \t\r\n", &save)))
                a.bytes[a.nbytes++] = (uint8_t)strtoul(tok, NULL, 16);
        } else if (!strcmp(tok, "text")) {
            char *rest = save ? save : "";
            size_t n = strcspn(rest, "\r\n");
            a.kind = A_SEND;
            a.bytes = malloc(n + 1);
            memcpy(a.bytes, rest, n);
            a.bytes[n] = '\n';
            a.nbytes = n + 1;
        } else if (!strcmp(tok, "enc")) {
            a.kind = A_ENC;
            a.k = atoi(arg(&save, line));
            a.v1 = strtol(arg(&save, line), NULL, 10);
            a.v2 = strtol(arg(&save, line), NULL, 10);
        } else if (!strcmp(tok, "encpin")) {
            char *w;
            a.kind = A_ENCPIN;
            a.k = atoi(arg(&save, line));
            w = arg(&save, line);
            a.v1 = !strcmp(w, "A") ? 1 : !strcmp(w, "B") ? 2 : !strcmp(w, "AB") ? 3 : 0;
            a.v2 = strtol(arg(&save, line), NULL, 10);
            if (!a.v1)
                die("encpin needs A, B or AB", w);
        } else if (!strcmp(tok, "adc")) {
            a.kind = A_ADC;
            a.k = atoi(arg(&save, line));
            a.v1 = strtol(arg(&save, line), NULL, 10);
        } else if (!strcmp(tok, "pwm")) {
            a.kind = A_PWM;
        } else if (!strcmp(tok, "peek")) {
            a.kind = A_PEEK;
            a.v1 = strtol(arg(&save, line), NULL, 0);
            a.v2 = strtol(arg(&save, line), NULL, 0);
        } else if (!strcmp(tok, "end")) {
            a.kind = A_END;
        } else {
            fprintf(stderr, "cs_sim: line %lu: unknown action '%s'\n", line, tok);
            exit(2);
        }
        if ((a.kind == A_ENC || a.kind == A_ENCPIN || a.kind == A_ADC) && (a.k < 0 || a.k > 3)) {
            fprintf(stderr, "cs_sim: line %lu: channel must be 0..3\n", line);
            exit(2);
        }
        actions[nactions++] = a;
    }
}

/* ---- observations ---- */
static void uart_out_cb(avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)param;
    printf("tx %" PRIu64 " %02x\n", avr->cycle, value & 0xFF);
}

static void pwm_state(char out[8][8])
{
    int k;
    for (k = 0; k < 8; ++k) {
        const sim_pwm_ch_t *c = &SIM_PWM[k];
        uint8_t com = (avr->data[c->tccra] >> c->com_shift) & 3;
        int ddr = (avr->data[c->ddr] >> c->bit) & 1;
        int port = (avr->data[c->port] >> c->bit) & 1;
        unsigned ocr = avr->data[c->ocr] | (c->wide ? (unsigned)avr->data[c->ocr + 1] << 8 : 0);
        if (!ddr)
            strcpy(out[k], "Z");
        else if (com == 2)
            snprintf(out[k], 8, "%u", ocr);
        else if (com == 0)
            strcpy(out[k], port ? "H" : "0");
        else
            strcpy(out[k], "I");
    }
}

static void pwm_print(int force, uint64_t cycle)
{
    char now[8][8];
    int k, changed = 0;
    pwm_state(now);
    for (k = 0; k < 8; ++k)
        if (strcmp(now[k], pwm_last[k]))
            changed = 1;
    if (!changed && !force)
        return;
    memcpy(pwm_last, now, sizeof now);
    printf("pwm %" PRIu64, cycle);
    for (k = 0; k < 8; ++k)
        printf(" %s", now[k]);
    printf("\n");
}

/* ---- inputs ---- */
/* The encoders drive their pins: tell the port so that the firmware's pull-ups (PORT bits of
 * input pins) do not override them whenever it writes PORTA/PORTD. */
static void set_external(void)
{
    avr_ioport_external_t d, a;
    uint8_t dv = 0, av = 0;
    int k;
    for (k = 0; k < NENC; ++k) {
        dv |= (uint8_t)(enc[k].a << k);
        av |= (uint8_t)(enc[k].b << (2 * k));
    }
    d.name = 'D';
    d.mask = 0x0F;
    d.value = dv;
    a.name = 'A';
    a.mask = 0x55;
    a.value = av;
    avr_ioctl(avr, AVR_IOCTL_IOPORT_SET_EXTERNAL('D'), &d);
    avr_ioctl(avr, AVR_IOCTL_IOPORT_SET_EXTERNAL('A'), &a);
}

static void enc_drive(int k, int a, int b, uint64_t when)
{
    enc_t *e = &enc[k];
    int old_a = e->a, old_b = e->b;
    e->a = a;
    e->b = b;
    if (a != old_a || b != old_b)
        set_external();
    e->a = old_a;
    e->b = old_b;
    if (a != e->a) {
        if (a && !e->a) {
            if (e->pending) {
                printf("merged %" PRIu64 " %d\n", when, k);
            } else {
                e->pending = 1;
                e->pending_since = when;
            }
        }
        e->a = a;
        avr_raise_irq(enc_a_irq[k], a);
    }
    if (b != e->b) {
        e->b = b;
        avr_raise_irq(enc_b_irq[k], b);
    }
}

static const int PHASE_A[4] = {0, 1, 1, 0};
static const int PHASE_B[4] = {0, 0, 1, 1};

static uint64_t enc_next_time(const enc_t *e)
{
    return e->start + (uint64_t)((double)(e->steps_done + 1) * e->quarter + 0.5);
}

static void uart_cycles(uint64_t *per_byte)
{
    *per_byte = (uint64_t)sim_uart0_bit_cycles(avr->data) * 11;
}

static void do_action(const action_t *a, uint64_t when)
{
    switch (a->kind) {
    case A_SEND:
        if (txq_len + a->nbytes > txq_cap) {
            txq_cap = (txq_len + a->nbytes) * 2;
            txq = realloc(txq, txq_cap);
        }
        memcpy(txq + txq_len, a->bytes, a->nbytes);
        txq_len += a->nbytes;
        if (line_free_at < when)
            line_free_at = when;
        break;
    case A_ENC: {
        enc_t *e = &enc[a->k];
        if (a->v1 <= 0)
            die("encoder rate must be > 0", NULL);
        e->active = a->v2 != 0;
        e->dir = a->v2 > 0 ? 1 : -1;
        e->steps_total = 4 * labs(a->v2);
        e->steps_done = 0;
        e->start = when;
        e->quarter = 16e6 / (4.0 * (double)a->v1);
        break;
    }
    case A_ENCPIN: {
        enc_t *e = &enc[a->k];
        int na = (a->v1 & 1) ? (int)a->v2 : e->a;
        int nb = (a->v1 & 2) ? (int)a->v2 : e->b;
        int p;
        enc_drive(a->k, na, nb, when);
        for (p = 0; p < 4; ++p)
            if (PHASE_A[p] == e->a && PHASE_B[p] == e->b)
                e->phase = p;
        break;
    }
    case A_ADC:
        adc_mv[a->k] = (uint32_t)a->v1;
        avr_raise_irq(adc_irq[a->k], adc_mv[a->k]);
        break;
    case A_PWM:
        pwm_print(1, when);
        break;
    case A_PEEK: {
        long i;
        printf("peek %" PRIu64 " 0x%04lx", when, a->v1);
        for (i = 0; i < a->v2; ++i)
            printf(" %02x", avr->data[(a->v1 + i) & 0xFFFF]);
        printf("\n");
        break;
    }
    case A_END:
        done = 1;
        break;
    }
}

/* The one cycle timer of the harness: everything due at `when`, then the next event time. */
static avr_cycle_count_t harness_timer(avr_t *a, avr_cycle_count_t when, void *param)
{
    uint64_t next;
    int k;
    (void)a;
    (void)param;
    while (next_action < nactions && actions[next_action].at <= when && !done)
        do_action(&actions[next_action++], when);
    for (k = 0; k < NENC; ++k) {
        enc_t *e = &enc[k];
        while (e->active && enc_next_time(e) <= when) {
            uint64_t t = enc_next_time(e);
            e->phase = (e->phase + e->dir + 4) & 3;
            e->steps_done++;
            enc_drive(k, PHASE_A[e->phase], PHASE_B[e->phase], t);
            if (e->steps_done >= e->steps_total)
                e->active = 0;
        }
    }
    if (txq_head < txq_len && line_free_at <= when) {
        uint64_t per_byte;
        uint8_t b = txq[txq_head++];
        uart_cycles(&per_byte);
        if (avr->data[A_UCSR0B] & 0x10) /* RXEN0 */
            avr_raise_irq(uart_in, b);
        else
            printf("drop %" PRIu64 " %02x\n", when, b);
        line_free_at = when + per_byte;
        if (txq_head == txq_len)
            txq_head = txq_len = 0;
    }
    if (when >= pwm_next) {
        pwm_print(0, when);
        pwm_next = when + pwm_poll;
    }
    if (done)
        return 0;
    next = pwm_next;
    if (next_action < nactions && actions[next_action].at < next)
        next = actions[next_action].at;
    for (k = 0; k < NENC; ++k)
        if (enc[k].active && enc_next_time(&enc[k]) < next)
            next = enc_next_time(&enc[k]);
    if (txq_head < txq_len && line_free_at < next)
        next = line_free_at;
    return next > when ? next : when + 1;
}

static void enc_edge_served(int k, uint64_t at)
{
    if (k < NENC && enc[k].pending) {
        uint64_t lat = at - enc[k].pending_since;
        if (lat > vs[k + 1].max_lat)
            vs[k + 1].max_lat = lat;
        enc[k].pending = 0;
    }
}

/* EIFR (simavr_fixes.h), with the edges it serves counted. */
static void eifr_write(avr_t *a, avr_io_addr_t addr, uint8_t v, void *param)
{
    (void)addr;
    (void)param;
    simfix_eifr_write(a, v, enc_edge_served);
}

static void hook_reset(avr_t *a)
{
    if (orig_reset)
        orig_reset(a);
    reset_seen = 1;
}

/* After every reset: what simavr's reset undoes or sets up in a way these tests cannot use. */
static void after_reset(void)
{
    int i;
    simfix_after_reset(avr);
    avr_cycle_timer_cancel(avr, harness_timer, NULL);
    avr_cycle_timer_register(avr, 1, harness_timer, NULL);
    depth = 0;
    booted = 0;
    cli_on = 0;
    for (i = 0; i < NENC; ++i)
        enc[i].pending = 0;
}

static inline uint16_t sp_now(void)
{
    return (uint16_t)(avr->data[R_SPL] | (avr->data[R_SPH] << 8));
}

static void profile_step(void)
{
    uint16_t sp = sp_now();
    uint32_t pc = avr->pc;
    if (hist) {
        /* the instruction just executed ran inside VEC's own code (not a nested handler) */
        if (hist_vec == 0 ? depth == 0 : (depth > 0 && stack_[depth - 1].vec == hist_vec))
            hist[hist_pc] += avr->cycle - hist_cyc;
        hist_pc = (pc >> 1) & 0x1FFFF;
        hist_cyc = avr->cycle;
    }
    if (sp < min_sp)
        min_sp = sp;
    if (avr->sreg[S_I])
        booted = 1;
    if (!avr->sreg[S_I] && booted) {
        if (!cli_on) {
            cli_on = 1;
            cli_start = avr->cycle;
            cli_pc = pc;
        }
    } else if (cli_on) {
        cli_on = 0;
        if (avr->cycle - cli_start > cli_max) {
            cli_max = avr->cycle - cli_start;
            cli_max_pc = cli_pc;
        }
    }
    /* returns: the return address popped and the PC there. Both, because a function's
     * prologue or epilogue moving SP by more than 255 bytes writes SPH and SPL one after the
     * other, and the SP between the two writes can be above the frame's for one instruction. */
    while (depth > 0 && sp > stack_[depth - 1].sp && pc == stack_[depth - 1].ret) {
        frame_t *f = &stack_[--depth];
        uint64_t incl = avr->cycle - f->entry;
        uint64_t excl = incl - f->nested;
        vstat_t *v = &vs[f->vec];
        v->count++;
        if (incl > v->max_incl)
            v->max_incl = incl;
        if (excl > v->max_excl)
            v->max_excl = excl;
        v->sum_excl += excl;
        if (runs_vec && f->vec == runs_vec)
            printf("run %" PRIu64 " %" PRIu64 " %" PRIu64 "\n", f->entry, incl, excl);
        if (depth > 0)
            stack_[depth - 1].nested += incl;
    }
    /* entries: the PC at a vector */
    if (avr->vector_size && pc % avr->vector_size == 0) {
        uint32_t vec = pc / avr->vector_size;
        if (vec >= 1 && vec < NVEC && depth < MAX_DEPTH &&
            (depth == 0 || stack_[depth - 1].sp != sp)) {
            frame_t *f = &stack_[depth++];
            f->vec = (int)vec;
            f->sp = sp;
            f->entry = avr->cycle;
            f->nested = 0;
            /* the 3-byte return address (word address, high byte at the lowest address) */
            f->ret = (((uint32_t)avr->data[(uint16_t)(sp + 1u)] << 16)
                      | ((uint32_t)avr->data[(uint16_t)(sp + 2u)] << 8)
                      | avr->data[(uint16_t)(sp + 3u)]) * 2u;

        }
    }
}

/* An INTn vector taken: its edge is served (the others, by the handler's EIFR write). */
static void enc_serviced(void)
{
    uint32_t pc = avr->pc;
    if (avr->vector_size && pc % avr->vector_size == 0) {
        uint32_t vec = pc / avr->vector_size;
        if (vec >= 1 && vec <= NENC)
            enc_edge_served((int)vec - 1, avr->cycle);
    }
}

int main(int argc, char **argv)
{
    const char *elf = NULL, *script = NULL;
    FILE *sf = stdin;
    int i;
    static char outbuf[1 << 20];

    setvbuf(stdout, outbuf, _IOFBF, sizeof outbuf);
    for (i = 1; i < argc; ++i) {
        if (!strcmp(argv[i], "--profile"))
            profile = 1;
        else if (!strcmp(argv[i], "--stop-on-reset"))
            stop_on_reset = 1;
        else if (!strcmp(argv[i], "--hist") && i + 1 < argc) {
            hist_vec = atoi(argv[++i]);
            hist = calloc(0x20000, sizeof *hist);
            profile = 1;
        } else if (!strcmp(argv[i], "--runs") && i + 1 < argc) {
            runs_vec = atoi(argv[++i]);
            profile = 1;
        } else if (!strcmp(argv[i], "--pwm-poll") && i + 1 < argc)
            pwm_poll = strtoull(argv[++i], NULL, 0);
        else if (!elf)
            elf = argv[i];
        else if (!script)
            script = argv[i];
        else
            die("usage: cs_sim [--profile] [--hist VEC] [--runs VEC] [--stop-on-reset] "
                "[--pwm-poll CYCLES] "
                "FIRMWARE.elf [SCRIPT|-]", NULL);
    }
    if (!elf)
        die("usage: cs_sim [--profile] [--hist VEC] [--runs VEC] [--stop-on-reset] "
                "[--pwm-poll CYCLES] "
                "FIRMWARE.elf [SCRIPT|-]", NULL);
    if (script && strcmp(script, "-")) {
        sf = fopen(script, "r");
        if (!sf)
            die("cannot open script", script);
    }
    load_script(sf);

    avr = simfix_load(elf, die);
    avr_register_io_write(avr, A_EIFR, eifr_write, NULL);
    orig_reset = avr->reset;
    avr->reset = hook_reset;

    avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT),
                            uart_out_cb, NULL);
    uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
    for (i = 0; i < NENC; ++i) {
        enc_a_irq[i] = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), i);     /* PD0..3 */
        enc_b_irq[i] = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('A'), 2 * i); /* PA0,2,4,6 */
    }
    for (i = 0; i < NADC; ++i)
        adc_irq[i] = avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + i);
    for (i = 0; i < 8; ++i)
        strcpy(pwm_last[i], "?");
    after_reset();
    set_external();
    for (i = 0; i < NENC; ++i) {
        avr_raise_irq(enc_a_irq[i], 0);
        avr_raise_irq(enc_b_irq[i], 0);
    }

    while (!done) {
        int st = avr_run(avr);
        if (profile)
            profile_step();
        enc_serviced();
        if (reset_seen) {
            reset_seen = 0;
            printf("reset %" PRIu64 " %02x\n", avr->cycle, avr->data[A_MCUSR]);
            if (stop_on_reset)
                break;
            after_reset();
        }
        if (st == cpu_Done || st == cpu_Crashed) {
            printf("crashed %" PRIu64 " pc 0x%x\n", avr->cycle, avr->pc);
            break;
        }
    }
    if (profile) {
        int v;
        for (v = 1; v < NVEC; ++v) {
            if (!vs[v].count)
                continue;
            printf("isr %d count %" PRIu64 " max_incl %" PRIu64 " max_excl %" PRIu64
                   " mean_excl %.1f",
                   v, vs[v].count, vs[v].max_incl, vs[v].max_excl,
                   (double)vs[v].sum_excl / (double)vs[v].count);
            if (v >= 1 && v <= NENC)
                printf(" max_latency %" PRIu64, vs[v].max_lat);
            printf("\n");
        }
        printf("stack min_sp 0x%04x\n", min_sp);
        printf("cli max %" PRIu64 " pc 0x%05x\n", cli_max, cli_max_pc);
        if (hist) {
            uint32_t w;
            for (w = 0; w < 0x20000; ++w)
                if (hist[w])
                    printf("hist 0x%05x %" PRIu64 "\n", w * 2, hist[w]);
        }
    }
    printf("end %" PRIu64 "\n", avr->cycle);
    return 0;
}
