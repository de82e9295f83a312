/* cablescaffold ATmega2560 layer: 4 quadrature encoders, A on INT0..INT3, B on PA0/2/4/6.
 *
 * One count per rising edge of A (x1 decoding, as the paper's Arduino sketch and the rig preset,
 * decoding = 1): B low at the edge = A leads B = +1 (cord wound in), B high = -1. Wire each
 * encoder so that winding its cord in makes A lead B (swap A and B otherwise). An interrupt that
 * finds A low again has seen an edge it cannot decode (a pulse shorter than the interrupt
 * latency, a glitch, or two edges merged into one request): it counts nothing and adds one to
 * hal_enc_err[k], which the tick hands to the core as cs_inputs_t.encoder_error.
 *
 * Latency budget: B must be sampled before it changes, a quarter pulse after A's edge: at the
 * rig's top speed (about 26k pulses/s per encoder) 9.6 us = 154 cycles; A stays high for half
 * a pulse (308 cycles), so a later sample shows as an error rather than a wrong count only
 * past 308. benchmarks/bench_firmware.py measures the worst latency.
 */
#include <avr/interrupt.h>
#include <avr/io.h>

#include "hal.h"
#include "pins.h"

volatile uint16_t hal_enc_raw[CS_FW_CABLES];
volatile uint8_t hal_enc_err[CS_FW_CABLES];

/* Every INTn handler serves all encoders whose edge is pending, from one sample of the pins
 * taken first thing. B is stable for a quarter pulse on either side of A's rising edge, so the
 * sample is exact if it comes within a quarter pulse of each pending edge: 154 cycles at 26k
 * pulses/s. Serving the pending edges together keeps the latency of coinciding edges that of
 * one handler instead of four in priority order, and the handler is written in assembly so
 * that the sample is its first instruction (vector + 5 cycles, where the compiler's prologue
 * put it 16 cycles in) and its run short (about 65 cycles with one edge, 110 with four).
 *
 * Order: sample B (PINA); read the flags (EIFR), and test A (PIND) only after that, so every
 * flagged edge came before its A test (B may be sampled just before an edge: it is stable
 * there too); save SREG; clear exactly the flags read (writing ones; an edge after the read
 * stays pending for the next run); add the entered vector's own flag (the hardware cleared it
 * on entry); then per encoder k with its flag set: A low -> hal_enc_err[k]++, else
 * hal_enc_raw[k] += B ? -1 : +1. */
#define ENC_ONE(k)                                                                           \
    "sbrs r20, " #k "\n\t"                       /* flag k set? */                           \
    "rjmp 1f\n\t"                                                                            \
    "sbis %[pind], " #k "\n\t"                   /* A still high? */                         \
    "rjmp 2f\n\t"                                                                            \
    "lds r24, hal_enc_raw+2*" #k "\n\t"                                                      \
    "lds r25, hal_enc_raw+2*" #k "+1\n\t"                                                    \
    "sbrc r18, 2*" #k "\n\t"                     /* B high: -2 then +1 */                    \
    "sbiw r24, 2\n\t"                                                                        \
    "adiw r24, 1\n\t"                                                                        \
    "sts hal_enc_raw+2*" #k "+1, r25\n\t"                                                    \
    "sts hal_enc_raw+2*" #k ", r24\n\t"                                                      \
    "rjmp 1f\n\t"                                                                            \
    "2: lds r24, hal_enc_err+" #k "\n\t"                                                     \
    "inc r24\n\t"                                                                            \
    "sts hal_enc_err+" #k ", r24\n\t"                                                        \
    "1:\n\t"

#define ENC_HANDLER(own)                                                                     \
    __asm__ __volatile__(                                                                    \
        "push r18\n\t"                                                                       \
        "in r18, %[pina]\n\t"        /* B first */                                          \
        "push r20\n\t"                                                                       \
        "in r20, %[eifr]\n\t"        /* the flags, then A: a flagged edge has A high */     \
        "push r24\n\t"                                                                       \
        "in r24, __SREG__\n\t"                                                               \
        "push r24\n\t"                                                                       \
        "push r25\n\t"                                                                       \
        "andi r20, %[mask]\n\t"                                                              \
        "out %[eifr], r20\n\t"                                                               \
        "ori r20, %[bit]\n\t"                                                                \
        ENC_ONE(0) ENC_ONE(1) ENC_ONE(2) ENC_ONE(3)                                          \
        "pop r25\n\t"                                                                        \
        "pop r24\n\t"                                                                        \
        "out __SREG__, r24\n\t"                                                              \
        "pop r24\n\t"                                                                        \
        "pop r20\n\t"                                                                        \
        "pop r18\n\t"                                                                        \
        "reti\n\t"                                                                           \
        :                                                                                    \
        : [pina] "I"(_SFR_IO_ADDR(CS_ENC_B_PIN)), [pind] "I"(_SFR_IO_ADDR(CS_ENC_A_PIN)),    \
          [eifr] "I"(_SFR_IO_ADDR(EIFR)), [mask] "M"(CS_ENC_A_MASK), [bit] "M"(own))

/* The bit layout the assembly assumes (pins.h): A of encoder k on bit k of PIND, B on bit 2k
 * of PINA, flag of INTk on bit k of EIFR. */
#if CS_ENC_A_MASK != 0x0F || CS_ENC_B_MASK != 0x55
#error "hal_encoder.c's handler assumes A on PD0..PD3 and B on PA0/PA2/PA4/PA6"
#endif

ISR(INT0_vect, ISR_NAKED) { ENC_HANDLER(_BV(INTF0)); }
ISR(INT1_vect, ISR_NAKED) { ENC_HANDLER(_BV(INTF1)); }
ISR(INT2_vect, ISR_NAKED) { ENC_HANDLER(_BV(INTF2)); }
ISR(INT3_vect, ISR_NAKED) { ENC_HANDLER(_BV(INTF3)); }

void hal_encoder_init(void)
{
    uint8_t k;
    for (k = 0; k < CS_FW_CABLES; ++k) {
        hal_enc_raw[k] = 0;
        hal_enc_err[k] = 0;
    }
    /* Inputs with pull-ups (open-collector encoders work; push-pull ones override them). */
    CS_ENC_A_DDR &= (uint8_t)~CS_ENC_A_MASK;
    CS_ENC_A_PORT |= CS_ENC_A_MASK;
    CS_ENC_B_DDR &= (uint8_t)~CS_ENC_B_MASK;
    CS_ENC_B_PORT |= CS_ENC_B_MASK;
    /* INT0..INT3 on rising edges (ISCn1:ISCn0 = 11), stale flags cleared, then enabled. */
    EICRA = _BV(ISC01) | _BV(ISC00) | _BV(ISC11) | _BV(ISC10) | _BV(ISC21) | _BV(ISC20) |
            _BV(ISC31) | _BV(ISC30);
    EIFR = CS_ENC_A_MASK;
    EIMSK |= CS_ENC_A_MASK;
}
