/* cablescaffold ATmega2560 layer: UART0 (pins 0/1) with interrupt-driven rings.
 *
 * 8N1, double speed (U2X0): UBRR0 = F_CPU / (8 * baud) - 1, exact at 16 MHz for 250000,
 * 500000 and 1000000 baud. The interrupts only move bytes: RX stores into the RX ring (counting
 * hardware overruns, framing errors and a full ring), UDRE sends from the TX ring and turns
 * itself off when the ring is empty. Both wake the main loop (hal_wake), which carries the bytes
 * to and from the core. Indices are single bytes, so each side's update is atomic.
 */
#include <avr/interrupt.h>
#include <avr/io.h>

#include "hal.h"

#if (F_CPU % (8UL * CS_BAUD)) != 0
#error "CS_BAUD is not exact at F_CPU with U2X: choose 250000, 500000 or 1000000 at 16 MHz"
#endif
#define UBRR_VALUE (F_CPU / (8UL * CS_BAUD) - 1UL)

#define RX_MASK (HAL_UART_RX_SIZE - 1u)
#define TX_MASK (HAL_UART_TX_SIZE - 1u)

static uint8_t rx_buf[HAL_UART_RX_SIZE];
static volatile uint8_t rx_head; /* written by the RX interrupt */
static volatile uint8_t rx_tail; /* written by the main loop */
static uint8_t tx_buf[HAL_UART_TX_SIZE];
static volatile uint8_t tx_head; /* written by the main loop */
static volatile uint8_t tx_tail; /* written by the UDRE interrupt */

volatile uint16_t hal_uart_rx_overrun;
volatile uint16_t hal_uart_rx_overflow;
volatile uint16_t hal_uart_frame_err;
volatile uint8_t hal_wake;

ISR(USART0_RX_vect)
{
    uint8_t st = UCSR0A;
    uint8_t b = UDR0;
    uint8_t h = rx_head;
    uint8_t n = (uint8_t)((h + 1u) & RX_MASK);
    if (st & _BV(DOR0))
        hal_uart_rx_overrun++;
    if (st & _BV(FE0)) {
        hal_uart_frame_err++;
    } else if (n == rx_tail) {
        hal_uart_rx_overflow++;
    } else {
        rx_buf[h] = b;
        rx_head = n;
    }
    hal_wake = 1;
}

ISR(USART0_UDRE_vect)
{
    uint8_t t = tx_tail;
    if (t == tx_head) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        hal_wake = 1;
        return;
    }
    UDR0 = tx_buf[t];
    t = (uint8_t)((t + 1u) & TX_MASK);
    tx_tail = t;
    if (t == (uint8_t)((tx_head + HAL_UART_TX_SIZE / 2u) & TX_MASK))
        hal_wake = 1; /* half empty: room for the main loop to refill */
}

void hal_uart_init(void)
{
    rx_head = rx_tail = 0;
    tx_head = tx_tail = 0;
    hal_uart_rx_overrun = hal_uart_rx_overflow = hal_uart_frame_err = 0;
    /* Mode and frame first, then the rate: simavr 1.6 derives its byte time when UBRR0 is
     * written, from the U2X0 and frame bits at that moment (the hardware does not care). */
    UCSR0A = _BV(U2X0);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00); /* 8N1 */
    UBRR0H = (uint8_t)(UBRR_VALUE >> 8);
    UBRR0L = (uint8_t)UBRR_VALUE;
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);
}

size_t hal_uart_read(uint8_t *buf, size_t max)
{
    size_t n = 0;
    uint8_t t = rx_tail;
    while (n < max && t != rx_head) {
        buf[n++] = rx_buf[t];
        t = (uint8_t)((t + 1u) & RX_MASK);
    }
    rx_tail = t;
    return n;
}

void hal_uart_fill_from_core(cs_core_t *core)
{
    for (;;) {
        uint8_t h = tx_head;
        uint8_t t = tx_tail;
        /* free bytes, keeping one slot empty; then the contiguous part of them */
        uint16_t space = (uint16_t)((uint8_t)(t - h - 1u) & TX_MASK);
        uint16_t contig = (uint16_t)(HAL_UART_TX_SIZE - h);
        size_t n;
        if (space == 0)
            break;
        if (contig > space)
            contig = space;
        n = cs_core_tx(core, &tx_buf[h], contig);
        if (n == 0)
            break;
        tx_head = (uint8_t)((h + n) & TX_MASK);
        UCSR0B |= _BV(UDRIE0); /* the UDRE interrupt is the only other writer of UCSR0B */
    }
}
