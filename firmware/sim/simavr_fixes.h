/* What simavr 1.6 leaves out or sets up in a way the firmware's harnesses cannot use, written
 * once for both (sim/cs_sim.c, the scripted harness; sim/cs_fil.c, firmware in the loop).
 * DESIGN.md lists the pitfalls: the sleep handler throttles to wall time; an INT pin in its
 * reset sense mode starts an interrupt storm; the UART's stdio flag echoes to the terminal.
 * And one the datasheet has and simavr does not: writing a one to an EIFR bit clears that
 * pending external interrupt (the encoder handler relies on it). */
#ifndef CS_SIMAVR_FIXES_H
#define CS_SIMAVR_FIXES_H

#include <stdint.h>

#include <string.h>

#include "avr_extint.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_interrupts.h"

/* Clear the pending INTn interrupts whose bits are set in v (INTn is vector n + 1 on the
 * ATmega2560); served(n, cycle), when given, is told of each one cleared. */
static inline void simfix_eifr_write(avr_t *a, uint8_t v, void (*served)(int, uint64_t))
{
    avr_int_table_p t = &a->interrupts;
    int i;
    for (i = 0; i < t->vector_count; ++i) {
        avr_int_vector_t *vec = t->vector[i];
        int k = (int)vec->vector - 1;
        if (k < 0 || k > 7 || !(v & (1u << k)))
            continue;
        if (vec->pending || avr_regbit_get(a, vec->raised)) {
            avr_clear_interrupt(a, vec);
            if (served)
                served(k, a->cycle);
        }
    }
}

/* The sleep handler replaced: a sleeping firmware runs at simulation speed, not wall time. */
static inline void simfix_noop_sleep(avr_t *a, avr_cycle_count_t how_long)
{
    (void)a;
    (void)how_long;
}

/* After every reset: no strict level triggering on INT0..INT7, no stdio or poll-sleep on
 * UART0 (both come back with the reset). */
static inline void simfix_after_reset(avr_t *avr)
{
    uint32_t flags = 0;
    int i;
    for (i = 0; i < 8; ++i)
        avr_extint_set_strict_lvl_trig(avr, (uint8_t)i, 0);
    avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
    flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
}

/* The ELF at path loaded into a new ATmega2560 at 16 MHz (the pin map and the timing both
 * harnesses assume), 5 V supplies when the ELF gives none, the sleep handler replaced;
 * fail(message, argument) is called (and must not return) on any error. */
static inline avr_t *simfix_load(const char *path, void (*fail)(const char *, const char *))
{
    elf_firmware_t fw;
    avr_t *avr;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(path, &fw) != 0)
        fail("cannot read the firmware (not an AVR ELF?)", path);
    if (!fw.mmcu[0])
        strcpy(fw.mmcu, "atmega2560");
    if (!fw.frequency)
        fw.frequency = 16000000;
    if (strcmp(fw.mmcu, "atmega2560"))
        fail("the harness drives the ATmega2560 pin map; the ELF is for", fw.mmcu);
    if (fw.frequency != 16000000)
        fail("the harness assumes a 16 MHz firmware", path);
    avr = avr_make_mcu_by_name(fw.mmcu);
    if (!avr)
        fail("simavr does not know the MCU", fw.mmcu);
    avr_init(avr);
    avr->log = 0;
    avr_load_firmware(avr, &fw);
    if (!avr->vcc)
        avr->vcc = avr->avcc = avr->aref = 5000;
    avr->sleep = simfix_noop_sleep;
    return avr;
}

#endif /* CS_SIMAVR_FIXES_H */
