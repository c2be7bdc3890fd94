/*
 * The serial line protocol between the host and the board, version 1 (docs/protocol.md).
 *
 * Portable C99, no AVR header: the firmware (main.c) and the host test programs
 * (host_vectors.c) compile the same file. The Python side is
 * sma_laguerre_control/hardware/protocol.py; firmware/test_vectors.txt holds the vectors both
 * pass.
 *
 * A frame on the line is COBS(type, payload, crc_lo, crc_hi) then one 0x00 byte; the CRC is
 * CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF) of type and payload; fields little-endian.
 */
#ifndef SMA_PROTOCOL_H
#define SMA_PROTOCOL_H

#include <stddef.h>
#include <stdint.h>

#define SMA_PROTOCOL_VERSION 1u
#define SMA_MAX_CHANNELS 2u
#define SMA_NOT_MEASURED 0xFFFFu
/* The longest encoded frame a reader accepts, delimiter excluded; and what an encoded frame
   plus its delimiter can take (IDENTIFY, the longest message, takes 25). */
#define SMA_MAX_FRAME 64u
#define SMA_FRAME_BUFFER (SMA_MAX_FRAME + 1u)

/* Type bytes: below 0x80 from the host, from 0x80 from the device. */
#define SMA_HELLO 0x01u
#define SMA_COMMAND 0x02u
#define SMA_IDENTIFY 0x81u
#define SMA_SAMPLE 0x82u

/* SAMPLE status flags: what happened in the period the sample closes. */
#define SMA_STATUS_HELD 0x01u         /* the duty was not the answer to the previous sample */
#define SMA_STATUS_TIMEOUT 0x02u      /* no command for too long (or none yet): duty 0 */
#define SMA_STATUS_DUTY_LIMITED 0x04u /* a duty was clamped to max_duty */
#define SMA_STATUS_HIGH_POWER 0x08u   /* the high-power time limit cut a channel */
#define SMA_STATUS_OVER_CURRENT 0x10u /* the over-current check cut a channel */
#define SMA_STATUS_SENSOR_RANGE 0x20u /* the position reading is at an ADC rail */
#define SMA_STATUS_RESET 0x40u        /* not greeted since the reset (or a bad HELLO) */
#define SMA_STATUS_REFUSED 0x80u      /* a frame was refused since the previous sample */

/* IDENTIFY measures bits. */
#define SMA_MEASURES_POSITION 0x01u
#define SMA_MEASURES_VOLTAGE 0x02u
#define SMA_MEASURES_CURRENT 0x04u

/* Results of decoding (sma_decode, sma_reader_feed). */
enum sma_result {
    SMA_OK = 0,        /* a message was decoded */
    SMA_PENDING,       /* no frame completed yet (or an empty frame, or garbage skipped) */
    SMA_ERR_COBS,      /* bad COBS */
    SMA_ERR_SHORT,     /* fewer than 3 bytes decoded */
    SMA_ERR_CRC,       /* bad CRC */
    SMA_ERR_TYPE,      /* unknown type byte */
    SMA_ERR_LENGTH,    /* wrong payload length for the type */
    SMA_ERR_VERSION,   /* IDENTIFY of another protocol version */
    SMA_ERR_VALUE,     /* a field out of its range */
    SMA_ERR_LONG       /* frame longer than SMA_MAX_FRAME */
};

typedef struct {
    uint8_t version;
} sma_hello;

/* What a board is and does: its build (config.h), as IDENTIFY reports it. */
typedef struct {
    uint8_t firmware[3];
    uint16_t sample_rate_hz;
    uint8_t channels;
    uint8_t measures;
    uint8_t adc_bits;
    uint8_t pwm_bits;
    uint16_t max_duty;
    uint16_t command_timeout_periods;
    uint16_t high_power_duty;
    uint16_t high_power_periods;
    uint16_t overcurrent_counts; /* SMA_NOT_MEASURED: no over-current check */
} sma_board;

typedef struct {
    uint8_t version;
    sma_board board;
} sma_identify;

typedef struct {
    uint16_t sequence;
    uint8_t channels;
    uint16_t duty[SMA_MAX_CHANNELS];
} sma_command;

typedef struct {
    uint16_t sequence;
    uint8_t status;
    uint16_t position;
    uint8_t channels;
    uint16_t duty[SMA_MAX_CHANNELS];
    uint16_t voltage[SMA_MAX_CHANNELS];
    uint16_t current[SMA_MAX_CHANNELS];
} sma_sample;

typedef struct {
    uint8_t type;
    union {
        sma_hello hello;
        sma_identify identify;
        sma_command command;
        sma_sample sample;
    } as;
} sma_message;

/* CRC-16/CCITT-FALSE: start from 0xFFFF (0x29B1 for "123456789"). */
uint16_t sma_crc16_update(uint16_t crc, uint8_t byte);
uint16_t sma_crc16(const uint8_t *data, size_t length);

/* COBS: encode `length` bytes into `out` (length + length / 254 + 1 bytes at most), no
   delimiter; return the encoded length. Decode `length` encoded bytes into `out` (at most
   `length` bytes); return the decoded length through `decoded`, SMA_OK or SMA_ERR_COBS. */
size_t sma_cobs_encode(const uint8_t *data, size_t length, uint8_t *out);
int sma_cobs_decode(const uint8_t *data, size_t length, uint8_t *out, size_t *decoded);

/* Messages: the payload of a message (return its length; 0 if it cannot be packed) and the
   message of a type byte and payload (SMA_OK, SMA_ERR_TYPE, SMA_ERR_LENGTH,
   SMA_ERR_VERSION or SMA_ERR_VALUE). */
size_t sma_pack(const sma_message *message, uint8_t *payload);
int sma_unpack(uint8_t type, const uint8_t *payload, size_t length, sma_message *message);

/* Frames: encode a message with its delimiter into `out` (SMA_FRAME_BUFFER bytes); return the
   length on the line (0 if it cannot be packed). Decode one frame (the bytes between two
   delimiters) into a message: SMA_OK or an error. */
size_t sma_encode(const sma_message *message, uint8_t *out);
int sma_decode(const uint8_t *frame, size_t length, sma_message *message);

/* A streaming reader: feed it one byte at a time. Returns SMA_OK when the byte (a
   delimiter) completes a message, an error when it completes a refused frame, SMA_PENDING
   otherwise. Unless started synchronised, the bytes before the first delimiter are garbage:
   skipped and counted, not an error. */
typedef struct {
    uint8_t buffer[SMA_MAX_FRAME];
    uint8_t length;
    uint8_t overflow;
    uint8_t synchronised;
    uint16_t garbage;   /* bytes skipped before the first delimiter */
} sma_reader;

void sma_reader_init(sma_reader *reader, uint8_t synchronised);
int sma_reader_feed(sma_reader *reader, uint8_t byte, sma_message *message);

#endif
