/*
 * Build options of the firmware, with their defaults: `make NAME=value` overrides each one
 * (firmware/README.md). The device announces them in IDENTIFY; the host adapts to them.
 */
#ifndef SMA_CONFIG_H
#define SMA_CONFIG_H

#define FIRMWARE_MAJOR 0
#define FIRMWARE_MINOR 1
#define FIRMWARE_PATCH 0

#ifndef BAUD
#define BAUD 1000000UL              /* exact at 16 MHz (UBRR 0); docs/protocol.md, budget */
#endif
#ifndef SAMPLE_RATE_HZ
#define SAMPLE_RATE_HZ 1000UL       /* Timer1: F_CPU / 8 / rate must be a whole number */
#endif
#ifndef CHANNELS
#define CHANNELS 1                  /* wires driven: 1 (D6) or 2 (D6, D3) */
#endif
#ifndef MEASURES
#define MEASURES 7                  /* 1 position (A0), 2 voltage (A1, A3), 4 current (A2, A4) */
#endif
#ifndef MAX_DUTY
#define MAX_DUTY 49152U             /* 75 %: set it to V_max / V_supply * 65535 for the wire */
#endif
#ifndef TIMEOUT_PERIODS
#define TIMEOUT_PERIODS 20U         /* hold a duty this many periods at most, then 0 */
#endif
#ifndef HIGH_POWER_DUTY
/* 68.75 % (2.75 V of a 4 V supply): above it is high power ... */
#define HIGH_POWER_DUTY 45056U
#endif
#ifndef HIGH_POWER_MS
#define HIGH_POWER_MS 8000UL        /* ... for at most this long, net of the time below it */
#endif
#ifndef OVERCURRENT_COUNTS
#define OVERCURRENT_COUNTS 900U     /* of 1023; 0xFFFF: no check (set it for your shunt) */
#endif
#ifndef POSITION_MIN
#define POSITION_MIN 2U             /* a position reading below this or ... */
#endif
#ifndef POSITION_MAX
#define POSITION_MAX 1021U          /* ... above this sets SENSOR_RANGE (a rail: unplugged) */
#endif

#define HIGH_POWER_PERIODS (HIGH_POWER_MS * SAMPLE_RATE_HZ / 1000UL)

#if CHANNELS != 1 && CHANNELS != 2
#error "CHANNELS must be 1 or 2"
#endif
#if MEASURES < 0 || MEASURES > 7
#error "MEASURES is a mask of 1 (position), 2 (voltage) and 4 (current)"
#endif
#if SAMPLE_RATE_HZ < 31 || SAMPLE_RATE_HZ > 4000
#error "SAMPLE_RATE_HZ must be in 31..4000"
#endif
#if HIGH_POWER_PERIODS > 65535UL
#error "HIGH_POWER_MS is too long for this sample rate (65535 periods at most)"
#endif
#if TIMEOUT_PERIODS < 1 || TIMEOUT_PERIODS > 65535
#error "TIMEOUT_PERIODS must be in 1..65535"
#endif
#if MAX_DUTY > 65535 || HIGH_POWER_DUTY > 65535
#error "duties are u16: 0..65535 = 0..100 %"
#endif

#endif
