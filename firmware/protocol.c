/*
 * The serial line protocol, version 1: CRC, COBS, messages, frames, a streaming reader.
 * Portable C99 (see protocol.h); the same rules as sma_laguerre_control/hardware/protocol.py.
 */
#include "protocol.h"

uint16_t sma_crc16_update(uint16_t crc, uint8_t byte)
{
    /* CRC-16/CCITT-FALSE a byte at a time without a table (RAM is scarce on the board). */
    uint8_t x = (uint8_t)((crc >> 8) ^ byte);
    x ^= (uint8_t)(x >> 4);
    return (uint16_t)((crc << 8) ^ ((uint16_t)x << 12) ^ ((uint16_t)x << 5) ^ x);
}

uint16_t sma_crc16(const uint8_t *data, size_t length)
{
    uint16_t crc = 0xFFFFu;
    size_t i;
    for (i = 0; i < length; i++) {
        crc = sma_crc16_update(crc, data[i]);
    }
    return crc;
}

size_t sma_cobs_encode(const uint8_t *data, size_t length, uint8_t *out)
{
    size_t code_index = 0;
    size_t n = 1;
    uint8_t code = 1;
    size_t i;
    for (i = 0; i < length; i++) {
        if (data[i] != 0) {
            out[n++] = data[i];
            code++;
        }
        /* Close the block at a zero, or at 254 data bytes if more follow. */
        if (data[i] == 0 || (code == 0xFFu && i + 1 < length)) {
            out[code_index] = code;
            code_index = n++;
            code = 1;
        }
    }
    out[code_index] = code;
    return n;
}

int sma_cobs_decode(const uint8_t *data, size_t length, uint8_t *out, size_t *decoded)
{
    size_t i = 0;
    size_t n = 0;
    if (length == 0) {
        return SMA_ERR_COBS;
    }
    while (i < length) {
        uint8_t code = data[i];
        size_t end = i + code;
        size_t j;
        if (code == 0 || end > length) {
            return SMA_ERR_COBS;
        }
        for (j = i + 1; j < end; j++) {
            if (data[j] == 0) {
                return SMA_ERR_COBS;
            }
            out[n++] = data[j];
        }
        i = end;
        if (code != 0xFFu && i < length) {
            out[n++] = 0;
        }
    }
    *decoded = n;
    return SMA_OK;
}

static uint8_t *put16(uint8_t *p, uint16_t value)
{
    p[0] = (uint8_t)(value & 0xFFu);
    p[1] = (uint8_t)(value >> 8);
    return p + 2;
}

static uint16_t get16(const uint8_t *p)
{
    return (uint16_t)(p[0] | ((uint16_t)p[1] << 8));
}

#define IDENTIFY_LENGTH 20u
#define SAMPLE_HEAD 5u

size_t sma_pack(const sma_message *message, uint8_t *payload)
{
    uint8_t *p = payload;
    uint8_t c;
    switch (message->type) {
    case SMA_HELLO:
        *p++ = message->as.hello.version;
        break;
    case SMA_IDENTIFY: {
        const sma_board *b = &message->as.identify.board;
        *p++ = message->as.identify.version;
        *p++ = b->firmware[0];
        *p++ = b->firmware[1];
        *p++ = b->firmware[2];
        p = put16(p, b->sample_rate_hz);
        *p++ = b->channels;
        *p++ = b->measures;
        *p++ = b->adc_bits;
        *p++ = b->pwm_bits;
        p = put16(p, b->max_duty);
        p = put16(p, b->command_timeout_periods);
        p = put16(p, b->high_power_duty);
        p = put16(p, b->high_power_periods);
        p = put16(p, b->overcurrent_counts);
        break;
    }
    case SMA_COMMAND: {
        const sma_command *m = &message->as.command;
        if (m->channels < 1 || m->channels > SMA_MAX_CHANNELS) {
            return 0;
        }
        p = put16(p, m->sequence);
        for (c = 0; c < m->channels; c++) {
            p = put16(p, m->duty[c]);
        }
        break;
    }
    case SMA_SAMPLE: {
        const sma_sample *m = &message->as.sample;
        if (m->channels < 1 || m->channels > SMA_MAX_CHANNELS) {
            return 0;
        }
        p = put16(p, m->sequence);
        *p++ = m->status;
        p = put16(p, m->position);
        for (c = 0; c < m->channels; c++) {
            p = put16(p, m->duty[c]);
            p = put16(p, m->voltage[c]);
            p = put16(p, m->current[c]);
        }
        break;
    }
    default:
        return 0;
    }
    return (size_t)(p - payload);
}

static int board_valid(const sma_board *b)
{
    return b->sample_rate_hz >= 1 && b->channels >= 1 && b->channels <= SMA_MAX_CHANNELS &&
           b->measures <= 7u && b->adc_bits >= 1 && b->adc_bits <= 16 && b->pwm_bits >= 1 &&
           b->pwm_bits <= 16 && b->command_timeout_periods >= 1;
}

int sma_unpack(uint8_t type, const uint8_t *payload, size_t length, sma_message *message)
{
    const uint8_t *p = payload;
    uint8_t c;
    message->type = type;
    switch (type) {
    case SMA_HELLO:
        if (length != 1) {
            return SMA_ERR_LENGTH;
        }
        message->as.hello.version = p[0];
        return SMA_OK;
    case SMA_IDENTIFY: {
        sma_board *b = &message->as.identify.board;
        /* Another version's IDENTIFY has a layout of its own: refused before its length. */
        if (length >= 1 && p[0] != SMA_PROTOCOL_VERSION) {
            return SMA_ERR_VERSION;
        }
        if (length != IDENTIFY_LENGTH) {
            return SMA_ERR_LENGTH;
        }
        message->as.identify.version = p[0];
        b->firmware[0] = p[1];
        b->firmware[1] = p[2];
        b->firmware[2] = p[3];
        b->sample_rate_hz = get16(p + 4);
        b->channels = p[6];
        b->measures = p[7];
        b->adc_bits = p[8];
        b->pwm_bits = p[9];
        b->max_duty = get16(p + 10);
        b->command_timeout_periods = get16(p + 12);
        b->high_power_duty = get16(p + 14);
        b->high_power_periods = get16(p + 16);
        b->overcurrent_counts = get16(p + 18);
        return board_valid(b) ? SMA_OK : SMA_ERR_VALUE;
    }
    case SMA_COMMAND: {
        sma_command *m = &message->as.command;
        if (length != 4 && length != 6) {
            return SMA_ERR_LENGTH;
        }
        m->sequence = get16(p);
        m->channels = (uint8_t)((length - 2) / 2);
        for (c = 0; c < SMA_MAX_CHANNELS; c++) {
            m->duty[c] = c < m->channels ? get16(p + 2 + 2 * c) : 0;
        }
        return SMA_OK;
    }
    case SMA_SAMPLE: {
        sma_sample *m = &message->as.sample;
        if (length != SAMPLE_HEAD + 6 && length != SAMPLE_HEAD + 12) {
            return SMA_ERR_LENGTH;
        }
        m->sequence = get16(p);
        m->status = p[2];
        m->position = get16(p + 3);
        m->channels = (uint8_t)((length - SAMPLE_HEAD) / 6);
        for (c = 0; c < SMA_MAX_CHANNELS; c++) {
            int here = c < m->channels;
            m->duty[c] = here ? get16(p + SAMPLE_HEAD + 6 * c) : 0;
            m->voltage[c] = here ? get16(p + SAMPLE_HEAD + 6 * c + 2) : SMA_NOT_MEASURED;
            m->current[c] = here ? get16(p + SAMPLE_HEAD + 6 * c + 4) : SMA_NOT_MEASURED;
        }
        return SMA_OK;
    }
    default:
        return SMA_ERR_TYPE;
    }
}

size_t sma_encode(const sma_message *message, uint8_t *out)
{
    /* type + the longest payload (IDENTIFY) + CRC */
    uint8_t body[1 + IDENTIFY_LENGTH + 2];
    size_t length = sma_pack(message, body + 1);
    uint16_t crc;
    size_t n;
    if (length == 0) {
        return 0;
    }
    body[0] = message->type;
    crc = sma_crc16(body, length + 1);
    put16(body + 1 + length, crc);
    n = sma_cobs_encode(body, length + 3, out);
    out[n++] = 0;
    return n;
}

int sma_decode(const uint8_t *frame, size_t length, sma_message *message)
{
    uint8_t body[SMA_MAX_FRAME];
    size_t n;
    int result;
    if (length > SMA_MAX_FRAME) {
        return SMA_ERR_LONG;
    }
    result = sma_cobs_decode(frame, length, body, &n);
    if (result != SMA_OK) {
        return result;
    }
    if (n < 3) {
        return SMA_ERR_SHORT;
    }
    if (sma_crc16(body, n - 2) != get16(body + n - 2)) {
        return SMA_ERR_CRC;
    }
    return sma_unpack(body[0], body + 1, n - 3, message);
}

void sma_reader_init(sma_reader *reader, uint8_t synchronised)
{
    reader->length = 0;
    reader->overflow = 0;
    reader->synchronised = synchronised;
    reader->garbage = 0;
}

int sma_reader_feed(sma_reader *reader, uint8_t byte, sma_message *message)
{
    uint8_t length;
    if (byte != 0) {
        if (reader->length < SMA_MAX_FRAME) {
            reader->buffer[reader->length++] = byte;
        } else {
            reader->overflow = 1;
        }
        return SMA_PENDING;
    }
    length = reader->length;
    reader->length = 0;
    if (!reader->synchronised) {
        reader->synchronised = 1;
        reader->garbage = (uint16_t)(reader->garbage + length);
        reader->overflow = 0;
        return SMA_PENDING;
    }
    if (reader->overflow) {
        reader->overflow = 0;
        return SMA_ERR_LONG;
    }
    if (length == 0) {
        return SMA_PENDING;
    }
    return sma_decode(reader->buffer, length, message);
}
