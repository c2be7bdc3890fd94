/*
 * Firmware of the SMA wire driver: an ATmega328P at 16 MHz (Arduino Uno or Nano), plain
 * avr-libc. The protocol is docs/protocol.md; the rules of the device are device.h.
 *
 * Pins (firmware/README.md, wiring):
 *   A0 position sensor (0..5 V)         D6 (OC0A, Timer0) gate of channel 0's MOSFET
 *   A1 wire voltage, channel 0          D3 (OC2B, Timer2) gate of channel 1's MOSFET
 *   A2 wire current, channel 0          D13 LED: on while a duty is above 0
 *   A3 wire voltage, channel 1          D0/D1 UART to the host (USB serial on the board)
 *   A4 wire current, channel 1
 *
 * Time: Timer1 interrupts at SAMPLE_RATE_HZ (CTC, prescaler 8) and starts the position
 * conversion; the main loop then decides the period's duty (device.c) and sends the SAMPLE as
 * soon as the position is read. At mid-period (Timer1 compare B) the ADC reads the voltages
 * and currents of the period, and the main loop checks them for over-current. The UART
 * is interrupt-driven both ways through ring buffers; the watchdog resets the board (gates
 * low) if ticks stop being handled for 30 ms.
 */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>
#include <stdint.h>
#include <util/atomic.h>

#include "config.h"
#include "device.h"
#include "protocol.h"

/* 115200 is 2.1 % off at 16 MHz: within what a UART takes when the other side is exact. */
#define BAUD_TOL 3
#include <util/setbaud.h>

#if F_CPU % (8UL * SAMPLE_RATE_HZ) != 0
#error "SAMPLE_RATE_HZ must divide F_CPU / 8: the device must keep the rate it announces"
#endif

#define ADC_POSITION 0u
#define ADC_IDLE 0xFFu

static const sma_config config = {
    {{FIRMWARE_MAJOR, FIRMWARE_MINOR, FIRMWARE_PATCH},
     SAMPLE_RATE_HZ, CHANNELS, MEASURES, 10, 8, MAX_DUTY, TIMEOUT_PERIODS, HIGH_POWER_DUTY,
     HIGH_POWER_PERIODS,
#if MEASURES & SMA_MEASURES_CURRENT
     OVERCURRENT_COUNTS},
#else
     SMA_NOT_MEASURED},
#endif
    POSITION_MIN, POSITION_MAX};

/* The ADC channels read during a period, in order: voltage and current of each channel. */
static uint8_t readings_mux[2 * CHANNELS];
static uint8_t readings_count;

static volatile uint8_t ticks;           /* Timer1 ticks, wrapping */
static volatile uint8_t adc_step = ADC_IDLE;
static volatile uint8_t position_wanted; /* a tick came while a reading was under way */
static volatile uint8_t position_ready;
static volatile uint16_t position;
static volatile uint8_t readings_ready;
static volatile uint16_t readings[2 * CHANNELS];

#define RX_SIZE 64u /* powers of two */
#define TX_SIZE 128u
static volatile uint8_t rx_buffer[RX_SIZE];
static volatile uint8_t rx_head, rx_tail;
static volatile uint8_t tx_buffer[TX_SIZE];
static volatile uint8_t tx_head, tx_tail;
static volatile uint8_t rx_lost;         /* bytes lost to a full buffer or a UART error */

static sma_device device;
static sma_reader reader;

/* The watchdog stays on after a watchdog reset: turn it off before anything else. */
void early_init(void) __attribute__((naked, used, section(".init3")));
void early_init(void)
{
    MCUSR = 0;
    wdt_disable();
}

static void adc_start(uint8_t mux)
{
    ADMUX = (uint8_t)(_BV(REFS0) | mux); /* AVcc reference */
    ADCSRA |= _BV(ADSC);
}

ISR(TIMER1_COMPA_vect)
{
    ticks++;
#if MEASURES & SMA_MEASURES_POSITION
    if (adc_step == ADC_IDLE) {
        adc_step = ADC_POSITION;
        adc_start(0);
    } else {
        position_wanted = 1;
    }
#else
    position = SMA_NOT_MEASURED;
    position_ready = 1;
#endif
}

ISR(ADC_vect)
{
    uint16_t value = ADC;
    uint8_t step = adc_step;
    if (step == ADC_POSITION) {
        position = value;
        position_ready = 1;
        step = ADC_IDLE;
    } else if (step != ADC_IDLE) {
        readings[step - 1u] = value;
        step++;
        if (step > readings_count) {
            readings_ready = 1;
            step = ADC_IDLE;
        }
    }
    if (position_wanted) {
        /* The tick wins: the readings of the period are dropped (reported not measured). */
        position_wanted = 0;
        step = ADC_POSITION;
    }
    adc_step = step;
    if (step == ADC_POSITION) {
        adc_start(0);
    } else if (step != ADC_IDLE) {
        adc_start(readings_mux[step - 1u]);
    }
}

/* Mid-period: the voltages and currents, five filter time constants after the duty changed. */
ISR(TIMER1_COMPB_vect)
{
    if (adc_step == ADC_IDLE && readings_count != 0) {
        adc_step = 1;
        adc_start(readings_mux[0]);
    }
}

ISR(USART_RX_vect)
{
    uint8_t status = UCSR0A;
    uint8_t byte = UDR0;
    uint8_t next = (uint8_t)((rx_head + 1u) & (RX_SIZE - 1u));
    if (status & (_BV(FE0) | _BV(DOR0) | _BV(UPE0))) {
        rx_lost++; /* the byte goes on: the frame's CRC refuses it */
    }
    if (next == rx_tail) {
        rx_lost++;
        return;
    }
    rx_buffer[rx_head] = byte;
    rx_head = next;
}

ISR(USART_UDRE_vect)
{
    if (tx_tail == tx_head) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_buffer[tx_tail];
    tx_tail = (uint8_t)((tx_tail + 1u) & (TX_SIZE - 1u));
}

/* Queue a whole frame, or nothing (a gap in the sequence tells the host). */
static void send(const sma_message *message)
{
    uint8_t frame[SMA_FRAME_BUFFER];
    uint8_t length = (uint8_t)sma_encode(message, frame);
    uint8_t head = tx_head;
    uint8_t free_bytes = (uint8_t)((tx_tail - head - 1u) & (TX_SIZE - 1u));
    uint8_t i;
    if (length == 0 || length > free_bytes) {
        return;
    }
    for (i = 0; i < length; i++) {
        tx_buffer[head] = frame[i];
        head = (uint8_t)((head + 1u) & (TX_SIZE - 1u));
    }
    tx_head = head;
    UCSR0B |= _BV(UDRIE0);
}

static void send_delimiter(void)
{
    uint8_t head = tx_head;
    tx_buffer[head] = 0;
    tx_head = (uint8_t)((head + 1u) & (TX_SIZE - 1u));
    UCSR0B |= _BV(UDRIE0);
}

/* PWM level of a duty: round(duty * 255 / 65535); phase-correct PWM, 0 is always low. */
static uint8_t level(uint16_t duty)
{
    return (uint8_t)(((uint32_t)duty * 255u + 32767u) / 65535u);
}

static void apply(const uint16_t *duty)
{
    uint8_t on = 0;
    OCR0A = level(duty[0]);
    on |= OCR0A;
#if CHANNELS == 2
    OCR2B = level(duty[1]);
    on |= OCR2B;
#endif
    if (on) {
        PORTB |= _BV(PB5);
    } else {
        PORTB &= (uint8_t)~_BV(PB5);
    }
}

static void setup(void)
{
    uint8_t n = 0;
    /* Gates low first (the outputs are inputs until now: a pull-down on each gate keeps the
       MOSFET off through a reset). */
    PORTD &= (uint8_t)~(_BV(PD6) | _BV(PD3));
    DDRD |= _BV(PD6) | _BV(PD3);
    DDRB |= _BV(PB5);

    /* Timer0 and Timer2: phase-correct 8-bit PWM, no prescaler: 31.4 kHz, non-inverting. */
    OCR0A = 0;
    TCCR0A = _BV(COM0A1) | _BV(WGM00);
    TCCR0B = _BV(CS00);
#if CHANNELS == 2
    OCR2B = 0;
    TCCR2A = _BV(COM2B1) | _BV(WGM20);
    TCCR2B = _BV(CS20);
#endif

    /* Timer1: CTC at the sample rate, prescaler 8. */
    TCCR1A = 0;
    TCCR1B = _BV(WGM12) | _BV(CS11);
    OCR1A = (uint16_t)(F_CPU / 8UL / SAMPLE_RATE_HZ - 1UL);
    OCR1B = (uint16_t)(F_CPU / 8UL / SAMPLE_RATE_HZ / 2UL);
    TIMSK1 = _BV(OCIE1A) | _BV(OCIE1B);

    /* ADC: AVcc reference, prescaler 64 (250 kHz: 52 us a conversion), interrupt. */
    DIDR0 = 0x1F; /* A0..A4: no digital input buffers */
    ADCSRA = _BV(ADEN) | _BV(ADIE) | _BV(ADPS2) | _BV(ADPS1);
#if MEASURES & SMA_MEASURES_VOLTAGE
    readings_mux[n++] = 1;
#endif
#if MEASURES & SMA_MEASURES_CURRENT
    readings_mux[n++] = 2;
#endif
#if CHANNELS == 2
#if MEASURES & SMA_MEASURES_VOLTAGE
    readings_mux[n++] = 3;
#endif
#if MEASURES & SMA_MEASURES_CURRENT
    readings_mux[n++] = 4;
#endif
#endif
    readings_count = n;

    /* UART: BAUD 8N1, interrupts. */
    UBRR0H = UBRRH_VALUE;
    UBRR0L = UBRRL_VALUE;
#if USE_2X
    UCSR0A |= _BV(U2X0);
#else
    UCSR0A &= (uint8_t)~_BV(U2X0);
#endif
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);

    wdt_enable(WDTO_30MS);
}

/* Spread the readings of the period over the device's channels. */
static void take_readings(void)
{
    uint16_t voltage[SMA_MAX_CHANNELS] = {SMA_NOT_MEASURED, SMA_NOT_MEASURED};
    uint16_t current[SMA_MAX_CHANNELS] = {SMA_NOT_MEASURED, SMA_NOT_MEASURED};
    uint8_t i = 0;
    uint8_t c;
    for (c = 0; c < CHANNELS; c++) {
#if MEASURES & SMA_MEASURES_VOLTAGE
        voltage[c] = readings[i++];
#endif
#if MEASURES & SMA_MEASURES_CURRENT
        current[c] = readings[i++];
#endif
    }
    (void)i;
    if (sma_device_measured(&device, voltage, current)) {
        apply(device.duty);
    }
}

int main(void)
{
    sma_message message;
    sma_message reply;
    uint8_t handled = 0;
    uint8_t waiting = 0;

    setup();
    sma_device_init(&device, &config);
    sma_reader_init(&reader, 0);
    apply(device.duty);
    /* A delimiter ends whatever the host's reader holds, then the device says who it is. */
    send_delimiter();
    sma_device_identify(&device, &message);
    send(&message);
    sei();

    for (;;) {
        uint8_t now;
        while (rx_tail != rx_head) {
            uint8_t byte = rx_buffer[rx_tail];
            int result;
            rx_tail = (uint8_t)((rx_tail + 1u) & (RX_SIZE - 1u));
            result = sma_reader_feed(&reader, byte, &message);
            if (sma_device_receive(&device, result, &message, &reply)) {
                send(&reply);
            }
        }
        if (rx_lost) {
            /* A byte lost or damaged on the way in: the host learns it from REFUSED. */
            ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
            {
                rx_lost = 0;
            }
            sma_device_receive(&device, SMA_ERR_CRC, &message, &reply);
        }
        if (readings_ready) {
            /* Before the tick: the readings belong to the period that the tick closes. */
            readings_ready = 0;
            take_readings();
        }
        now = ticks;
        if (now != handled) {
            /* Ticks missed by a late loop are samples lost: the sequence skips them. */
            device.sequence = (uint16_t)(device.sequence + (uint8_t)(now - handled - 1u));
            handled = now;
            wdt_reset();
            sma_device_tick(&device);
            apply(device.duty);
            waiting = 1;
        }
        if (waiting && position_ready) {
            uint16_t value;
            ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
            {
                value = position;
                position_ready = 0;
            }
            waiting = 0;
            sma_device_sample(&device, value, &message);
            send(&message);
        }
    }
}
