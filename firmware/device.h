/*
 * The device's side of the protocol and its safety, without hardware (docs/protocol.md,
 * "The device"). Portable C99: main.c drives it from the timer, the ADC and the UART;
 * host_safety.c drives it on the host and checks every rule.
 *
 * A period starts at a tick. At the tick k, sma_device_tick() closes period k-1 and decides
 * the duty of period k: the newest accepted command's, through the limits below. Then
 * sma_device_sample() makes SAMPLE k: the position read at tick k, and the duty, voltage,
 * current and flags of period k-1. sma_device_measured() takes the voltage and current read
 * during period k (cuts a channel at once on over-current). sma_device_receive() takes each
 * frame the reader completes, and says when an IDENTIFY must be sent.
 *
 * Limits, per channel:
 * - command timeout: a command is held for at most command_timeout_periods ticks without a
 *   newer one, then the duty is 0 (TIMEOUT) until a command is accepted; before the first
 *   command after a reset or a HELLO, the duty is 0;
 * - max_duty: a higher duty is clamped (DUTY_LIMITED);
 * - high power: each period driven above high_power_duty adds one to a count, each period at
 *   or below it takes one off (down to 0); a period above it that would take the count past
 *   high_power_periods is cut to 0 (HIGH_POWER), and so is every one after it until the
 *   commanded duty is at or below high_power_duty (the wire earns back high-power time one
 *   period per period below the threshold);
 * - over-current: a current reading above overcurrent_counts cuts the channel at once
 *   (OVER_CURRENT) until a command asks 0 for it.
 */
#ifndef SMA_DEVICE_H
#define SMA_DEVICE_H

#include <stdint.h>

#include "protocol.h"

typedef struct {
    sma_board board;              /* what IDENTIFY reports */
    uint16_t position_min;        /* a position reading below this or above position_max */
    uint16_t position_max;        /* sets SENSOR_RANGE */
} sma_config;

typedef struct {
    const sma_config *config;
    uint16_t sequence;          /* of the next sample */
    uint8_t sent;               /* a sample has been sent since the reset */
    uint8_t greeted;            /* a HELLO of this version came since the reset */
    uint8_t have_command;       /* a command was accepted since the reset or the HELLO */
    uint8_t fresh;              /* a command was accepted since the last tick */
    uint16_t command_sequence;  /* the newest accepted command's */
    uint16_t command_duty[SMA_MAX_CHANNELS];
    uint16_t missed;            /* consecutive ticks without a new command */
    uint16_t high_power[SMA_MAX_CHANNELS];
    uint8_t high_power_cut[SMA_MAX_CHANNELS];
    uint8_t over_current_cut[SMA_MAX_CHANNELS];
    uint8_t refused;            /* frames refused since the last sample */
    /* The period under way (since the last tick). */
    uint16_t duty[SMA_MAX_CHANNELS];
    uint16_t voltage[SMA_MAX_CHANNELS];
    uint16_t current[SMA_MAX_CHANNELS];
    uint8_t flags;
    /* The period closed by the last tick, for its sample. */
    uint16_t closed_duty[SMA_MAX_CHANNELS];
    uint16_t closed_voltage[SMA_MAX_CHANNELS];
    uint16_t closed_current[SMA_MAX_CHANNELS];
    uint8_t closed_flags;
} sma_device;

/* Start as after a reset: duty 0, not greeted. */
void sma_device_init(sma_device *device, const sma_config *config);

/* The IDENTIFY that describes this device. */
void sma_device_identify(const sma_device *device, sma_message *identify);

/* A result of sma_reader_feed (SMA_OK with its message, or an error). Returns 1 when
   `reply` holds an IDENTIFY to send (the answer to a HELLO), else 0. */
int sma_device_receive(sma_device *device, int result, const sma_message *message,
                       sma_message *reply);

/* The tick that starts a period: closes the last one and decides device->duty. */
void sma_device_tick(sma_device *device);

/* SAMPLE of this tick: `position` read at the tick and the closed period. */
void sma_device_sample(sma_device *device, uint16_t position, sma_message *sample);

/* Voltage and current read during the period (SMA_NOT_MEASURED where not read). Returns a bit
   per channel that the over-current check has just cut (device->duty is then 0 there). */
uint8_t sma_device_measured(sma_device *device, const uint16_t *voltage,
                            const uint16_t *current);

#endif
