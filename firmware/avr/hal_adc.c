/* cablescaffold ATmega2560 layer: current sense on ADC0..ADC3 (A0..A3), AVcc reference.
 *
 * The ADC runs on its own: each conversion-complete interrupt stores the result, selects the
 * next channel and starts the next conversion, so the control tick only copies the latest
 * values and never waits. Prescaler 128: 125 kHz ADC clock (within the 50-200 kHz range for
 * 10 bits), 13 ADC clocks = 104 us per conversion, each channel refreshed every 416 us (2.4 kHz,
 * twice per tick even at 1 kHz). The conversion of a sense voltage to amperes (sense resistance,
 * reference) is the core's, from its configuration.
 */
#include <avr/interrupt.h>
#include <avr/io.h>

#include "hal.h"
#include "pins.h"

volatile uint16_t hal_adc_val[CS_FW_CABLES];
static uint8_t adc_ch;

#define ADMUX_AVCC (_BV(REFS0))
#define ADCSRA_RUN (_BV(ADEN) | _BV(ADIE) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0))

ISR(ADC_vect)
{
    uint8_t ch = adc_ch;
    hal_adc_val[ch] = ADC;
    ch = (uint8_t)((ch + 1u) & (CS_ADC_CHANNELS - 1u));
    adc_ch = ch;
    ADMUX = ADMUX_AVCC | ch;
    ADCSRA = ADCSRA_RUN | _BV(ADSC);
}

void hal_adc_init(void)
{
    uint8_t k;
    for (k = 0; k < CS_FW_CABLES; ++k)
        hal_adc_val[k] = 0;
    DIDR0 = CS_ADC_DIDR0_MASK; /* no digital input buffers on A0..A3 */
    ADCSRB = 0;                /* MUX5 = 0 (ADC0..7), free of auto-trigger */
    adc_ch = 0;
    ADMUX = ADMUX_AVCC;
    ADCSRA = ADCSRA_RUN | _BV(ADSC);
}
