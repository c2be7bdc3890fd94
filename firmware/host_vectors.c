/*
 * protocol.c against the shared test vectors (test_vectors.txt), on the host:
 *
 *   gcc -std=c99 -o host_vectors host_vectors.c protocol.c && ./host_vectors test_vectors.txt
 *
 * (`make check` does it.) Prints each failure with its line and exits 1 if any; the Python
 * side, test/test_protocol.py, passes the same file.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "protocol.h"

#define MAX_BYTES 2048
#define MAX_LINE 8192

static int failures;
static int line_number;
static const char *path = "test_vectors.txt";

static void fail(const char *what)
{
    fprintf(stderr, "%s:%d: %s\n", path, line_number, what);
    failures++;
}

static int hex_digit(char c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    return -1;
}

static int hex_byte(const char *p)
{
    int high = hex_digit(p[0]);
    int low = high < 0 ? -1 : hex_digit(p[1]);
    return low < 0 ? -1 : high * 16 + low;
}

/* Bytes of a token: hex in chunks joined by '.', XX*N repeats, XX-YY ranges, '-' empty.
   Returns the length, or -1. */
static long parse_bytes(const char *token, uint8_t *out)
{
    long n = 0;
    const char *p = token;
    if (strcmp(token, "-") == 0) {
        return 0;
    }
    while (*p) {
        const char *end = strchr(p, '.');
        size_t length = end ? (size_t)(end - p) : strlen(p);
        int first = length >= 2 ? hex_byte(p) : -1;
        if (first < 0) {
            return -1;
        }
        if (length > 2 && p[2] == '*') {
            long count = strtol(p + 3, NULL, 10);
            if (count <= 0 || n + count > MAX_BYTES) {
                return -1;
            }
            while (count--) {
                out[n++] = (uint8_t)first;
            }
        } else if (length == 5 && p[2] == '-') {
            int last = hex_byte(p + 3);
            int b;
            if (last < first || n + (last - first + 1) > MAX_BYTES) {
                return -1;
            }
            for (b = first; b <= last; b++) {
                out[n++] = (uint8_t)b;
            }
        } else {
            size_t i;
            if (length % 2 != 0 || n + (long)(length / 2) > MAX_BYTES) {
                return -1;
            }
            for (i = 0; i < length; i += 2) {
                int b = hex_byte(p + i);
                if (b < 0) {
                    return -1;
                }
                out[n++] = (uint8_t)b;
            }
        }
        p += length;
        if (*p == '.') {
            p++;
        }
    }
    return n;
}

/* The values of a field name=v[,v...] among the tokens; returns how many (0: absent). */
static int field(char **tokens, int count, const char *name, long *values, int most)
{
    size_t length = strlen(name);
    int i;
    for (i = 0; i < count; i++) {
        if (strncmp(tokens[i], name, length) == 0 && tokens[i][length] == '=') {
            const char *p = tokens[i] + length + 1;
            int n = 0;
            while (*p && n < most) {
                char *end;
                values[n++] = strtol(p, &end, 0);
                p = *end == ',' ? end + 1 : end;
            }
            return n;
        }
    }
    return 0;
}

static long one(char **tokens, int count, const char *name)
{
    long value = 0;
    if (field(tokens, count, name, &value, 1) != 1) {
        fail(name);
    }
    return value;
}

static int message_of(const char *name, char **tokens, int count, sma_message *m)
{
    long values[3];
    int c;
    memset(m, 0, sizeof *m);
    if (strcmp(name, "hello") == 0) {
        m->type = SMA_HELLO;
        m->as.hello.version = (uint8_t)one(tokens, count, "version");
    } else if (strcmp(name, "identify") == 0) {
        sma_identify *i = &m->as.identify;
        m->type = SMA_IDENTIFY;
        i->version = (uint8_t)one(tokens, count, "version");
        if (field(tokens, count, "firmware", values, 3) != 3) {
            fail("firmware");
        }
        for (c = 0; c < 3; c++) {
            i->board.firmware[c] = (uint8_t)values[c];
        }
        i->board.sample_rate_hz = (uint16_t)one(tokens, count, "sample_rate_hz");
        i->board.channels = (uint8_t)one(tokens, count, "channels");
        i->board.measures = (uint8_t)one(tokens, count, "measures");
        i->board.adc_bits = (uint8_t)one(tokens, count, "adc_bits");
        i->board.pwm_bits = (uint8_t)one(tokens, count, "pwm_bits");
        i->board.max_duty = (uint16_t)one(tokens, count, "max_duty");
        i->board.command_timeout_periods = (uint16_t)one(tokens, count, "command_timeout_periods");
        i->board.high_power_duty = (uint16_t)one(tokens, count, "high_power_duty");
        i->board.high_power_periods = (uint16_t)one(tokens, count, "high_power_periods");
        i->board.overcurrent_counts = (uint16_t)one(tokens, count, "overcurrent_counts");
    } else if (strcmp(name, "command") == 0) {
        sma_command *k = &m->as.command;
        m->type = SMA_COMMAND;
        k->sequence = (uint16_t)one(tokens, count, "sequence");
        k->channels = (uint8_t)field(tokens, count, "duty", values, SMA_MAX_CHANNELS);
        for (c = 0; c < k->channels; c++) {
            k->duty[c] = (uint16_t)values[c];
        }
    } else if (strcmp(name, "sample") == 0) {
        sma_sample *s = &m->as.sample;
        long voltage[SMA_MAX_CHANNELS];
        long current[SMA_MAX_CHANNELS];
        m->type = SMA_SAMPLE;
        s->sequence = (uint16_t)one(tokens, count, "sequence");
        s->status = (uint8_t)one(tokens, count, "status");
        s->position = (uint16_t)one(tokens, count, "position");
        s->channels = (uint8_t)field(tokens, count, "duty", values, SMA_MAX_CHANNELS);
        if (field(tokens, count, "voltage", voltage, SMA_MAX_CHANNELS) != s->channels ||
            field(tokens, count, "current", current, SMA_MAX_CHANNELS) != s->channels) {
            fail("voltage and current must have as many channels as duty");
        }
        for (c = 0; c < (int)SMA_MAX_CHANNELS; c++) {
            int here = c < s->channels;
            s->duty[c] = here ? (uint16_t)values[c] : 0;
            s->voltage[c] = here ? (uint16_t)voltage[c] : SMA_NOT_MEASURED;
            s->current[c] = here ? (uint16_t)current[c] : SMA_NOT_MEASURED;
        }
    } else {
        fail("unknown message name");
        return 0;
    }
    return 1;
}

static const char *type_name(uint8_t type)
{
    switch (type) {
    case SMA_HELLO:
        return "hello";
    case SMA_IDENTIFY:
        return "identify";
    case SMA_COMMAND:
        return "command";
    case SMA_SAMPLE:
        return "sample";
    default:
        return "?";
    }
}

static int same_message(const sma_message *a, const sma_message *b)
{
    int c;
    if (a->type != b->type) {
        return 0;
    }
    switch (a->type) {
    case SMA_HELLO:
        return a->as.hello.version == b->as.hello.version;
    case SMA_IDENTIFY: {
        const sma_board *x = &a->as.identify.board;
        const sma_board *y = &b->as.identify.board;
        return a->as.identify.version == b->as.identify.version &&
               memcmp(x->firmware, y->firmware, 3) == 0 &&
               x->sample_rate_hz == y->sample_rate_hz && x->channels == y->channels &&
               x->measures == y->measures && x->adc_bits == y->adc_bits &&
               x->pwm_bits == y->pwm_bits && x->max_duty == y->max_duty &&
               x->command_timeout_periods == y->command_timeout_periods &&
               x->high_power_duty == y->high_power_duty &&
               x->high_power_periods == y->high_power_periods &&
               x->overcurrent_counts == y->overcurrent_counts;
    }
    case SMA_COMMAND:
        if (a->as.command.sequence != b->as.command.sequence ||
            a->as.command.channels != b->as.command.channels) {
            return 0;
        }
        for (c = 0; c < a->as.command.channels; c++) {
            if (a->as.command.duty[c] != b->as.command.duty[c]) {
                return 0;
            }
        }
        return 1;
    case SMA_SAMPLE:
        if (a->as.sample.sequence != b->as.sample.sequence ||
            a->as.sample.status != b->as.sample.status ||
            a->as.sample.position != b->as.sample.position ||
            a->as.sample.channels != b->as.sample.channels) {
            return 0;
        }
        for (c = 0; c < a->as.sample.channels; c++) {
            if (a->as.sample.duty[c] != b->as.sample.duty[c] ||
                a->as.sample.voltage[c] != b->as.sample.voltage[c] ||
                a->as.sample.current[c] != b->as.sample.current[c]) {
                return 0;
            }
        }
        return 1;
    default:
        return 0;
    }
}

static const char *reason_name(int result)
{
    switch (result) {
    case SMA_ERR_COBS:
        return "cobs";
    case SMA_ERR_SHORT:
        return "short";
    case SMA_ERR_CRC:
        return "crc";
    case SMA_ERR_TYPE:
        return "type";
    case SMA_ERR_LENGTH:
        return "length";
    case SMA_ERR_VERSION:
        return "version";
    case SMA_ERR_VALUE:
        return "value";
    case SMA_ERR_LONG:
        return "long";
    default:
        return "?";
    }
}

/* Feed bytes to a reader; write the outcome of each delimiter, comma-separated. */
static void outcomes(const uint8_t *data, long length, uint8_t synchronised, char *out,
                     size_t size)
{
    sma_reader reader;
    sma_message message;
    long i;
    out[0] = '\0';
    sma_reader_init(&reader, synchronised);
    for (i = 0; i < length; i++) {
        uint16_t garbage = reader.garbage;
        int result = sma_reader_feed(&reader, data[i], &message);
        char one_outcome[32];
        if (data[i] != 0) {
            if (result != SMA_PENDING) {
                fail("the reader completed a frame without a delimiter");
            }
            continue;
        }
        if (result == SMA_OK) {
            snprintf(one_outcome, sizeof one_outcome, "ok:%s", type_name(message.type));
        } else if (result == SMA_PENDING) {
            snprintf(one_outcome, sizeof one_outcome, "%s",
                     reader.garbage != garbage ? "garbage" : "empty");
        } else {
            snprintf(one_outcome, sizeof one_outcome, "%s", reason_name(result));
        }
        if (out[0] != '\0') {
            strncat(out, ",", size - strlen(out) - 1);
        }
        strncat(out, one_outcome, size - strlen(out) - 1);
    }
}

static void check_line(char *line)
{
    static uint8_t a[MAX_BYTES];
    static uint8_t b[MAX_BYTES + MAX_BYTES / 254 + 2];
    static uint8_t c[MAX_BYTES];
    char *tokens[32];
    int count = 0;
    char *token = strtok(line, " \t\r\n");
    while (token && count < 32) {
        tokens[count++] = token;
        token = strtok(NULL, " \t\r\n");
    }
    if (count == 0 || tokens[0][0] == '#') {
        return;
    }
    if (strcmp(tokens[0], "crc16") == 0 && count == 3) {
        long n = parse_bytes(tokens[1], a);
        if (n < 0) {
            fail("bad bytes");
        } else if (sma_crc16(a, (size_t)n) != (uint16_t)strtol(tokens[2], NULL, 16)) {
            fail("crc16 differs");
        }
    } else if (strcmp(tokens[0], "cobs") == 0 && count == 3) {
        long n = parse_bytes(tokens[1], a);
        long m = parse_bytes(tokens[2], c);
        size_t decoded = 0;
        if (n < 0 || m < 0) {
            fail("bad bytes");
        } else if (sma_cobs_encode(a, (size_t)n, b) != (size_t)m || memcmp(b, c, (size_t)m)) {
            fail("COBS encoding differs");
        } else if (sma_cobs_decode(c, (size_t)m, b, &decoded) != SMA_OK ||
                   decoded != (size_t)n || memcmp(b, a, (size_t)n)) {
            fail("COBS decoding differs");
        }
    } else if (strcmp(tokens[0], "frame") == 0 && count >= 4) {
        sma_message expected;
        sma_message decoded;
        long m = parse_bytes(tokens[count - 1], c);
        size_t n;
        if (m < 2 || !message_of(tokens[1], tokens + 2, count - 3, &expected)) {
            fail("bad frame vector");
            return;
        }
        n = sma_encode(&expected, b);
        if (n != (size_t)m || memcmp(b, c, n)) {
            fail("the encoded frame differs");
        }
        if (sma_decode(c, (size_t)m - 1, &decoded) != SMA_OK ||
            !same_message(&decoded, &expected)) {
            fail("the decoded message differs");
        }
    } else if (strcmp(tokens[0], "refuse") == 0 && count == 3) {
        char got[256];
        long m = parse_bytes(tokens[2], c);
        if (m < 0) {
            fail("bad bytes");
            return;
        }
        outcomes(c, m, 1, got, sizeof got);
        /* The one refusal; an empty frame after it is no outcome. */
        if (strncmp(got, tokens[1], strlen(tokens[1])) != 0 ||
            (got[strlen(tokens[1])] != '\0' && strcmp(got + strlen(tokens[1]), ",empty"))) {
            fprintf(stderr, "  expected %s, got %s\n", tokens[1], got);
            fail("refusal differs");
        }
    } else if (strcmp(tokens[0], "stream") == 0 && count == 3) {
        char got[512];
        long m = parse_bytes(tokens[2], c);
        if (m < 0) {
            fail("bad bytes");
            return;
        }
        outcomes(c, m, 0, got, sizeof got);
        if (strcmp(got, tokens[1]) != 0) {
            fprintf(stderr, "  expected %s, got %s\n", tokens[1], got);
            fail("stream outcomes differ");
        }
    } else {
        fail("unknown vector");
    }
}

int main(int argc, char **argv)
{
    static char line[MAX_LINE];
    FILE *file;
    int vectors = 0;
    if (argc != 2) {
        fprintf(stderr, "usage: %s test_vectors.txt\n", argv[0]);
        return 2;
    }
    path = argv[1];
    file = fopen(path, "r");
    if (!file) {
        perror(argv[1]);
        return 2;
    }
    while (fgets(line, sizeof line, file)) {
        line_number++;
        if (line[0] != '#' && strspn(line, " \t\r\n") != strlen(line)) {
            vectors++;
        }
        check_line(line);
    }
    fclose(file);
    if (vectors == 0) {
        fprintf(stderr, "%s: no vectors\n", argv[1]);
        return 1;
    }
    if (failures) {
        fprintf(stderr, "%d of %d vectors failed\n", failures, vectors);
        return 1;
    }
    printf("%d vectors passed\n", vectors);
    return 0;
}
