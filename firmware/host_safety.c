/*
 * The device's rules (device.c) on the host, without a board: timing of commands, hold and
 * timeout, the acceptance window, the duty clamp, the high-power limit, the over-current cut,
 * the sensor range, greeting and versions. `make check` runs it; exits 1 on a failure.
 */
#include <stdio.h>
#include <string.h>

#include "device.h"

static int failures;
static int checks;

#define CHECK(condition)                                                              \
    do {                                                                              \
        checks++;                                                                     \
        if (!(condition)) {                                                           \
            fprintf(stderr, "%s:%d: %s\n", __FILE__, __LINE__, #condition);           \
            failures++;                                                               \
        }                                                                             \
    } while (0)

static const sma_config config = {
    {{0, 1, 0}, 1000, 2, 7, 10, 8,
     50000,  /* max_duty */
     5,      /* command_timeout_periods */
     40000,  /* high_power_duty */
     10,     /* high_power_periods */
     900},   /* overcurrent_counts */
    2, 1021  /* position range */
};

static sma_device device;
static sma_message sample; /* the last one sent */

static void start(void)
{
    sma_message hello;
    sma_message reply;
    sma_device_init(&device, &config);
    hello.type = SMA_HELLO;
    hello.as.hello.version = SMA_PROTOCOL_VERSION;
    sma_device_receive(&device, SMA_OK, &hello, &reply);
}

/* A tick and its sample (position 500). */
static const sma_sample *tick(void)
{
    sma_device_tick(&device);
    sma_device_sample(&device, 500, &sample);
    return &sample.as.sample;
}

/* Send a COMMAND; return whether the device accepted it. */
static int command(uint16_t sequence, uint8_t channels, uint16_t duty0, uint16_t duty1)
{
    sma_message message;
    sma_message reply;
    uint8_t refused = device.refused;
    message.type = SMA_COMMAND;
    message.as.command.sequence = sequence;
    message.as.command.channels = channels;
    message.as.command.duty[0] = duty0;
    message.as.command.duty[1] = duty1;
    sma_device_receive(&device, SMA_OK, &message, &reply);
    return device.refused == refused;
}

/* Answer the last sample. */
static int answer(uint16_t duty0, uint16_t duty1)
{
    return command(sample.as.sample.sequence, 2, duty0, duty1);
}

static void test_reset_and_greeting(void)
{
    sma_message hello;
    sma_message reply;
    const sma_sample *s;
    sma_device_init(&device, &config);
    s = tick();
    CHECK(s->sequence == 0);
    CHECK(s->status == (SMA_STATUS_TIMEOUT | SMA_STATUS_RESET));
    CHECK(s->duty[0] == 0 && s->voltage[0] == SMA_NOT_MEASURED);
    CHECK(!answer(30000, 0)); /* not greeted: refused */
    s = tick();
    CHECK(s->status & SMA_STATUS_REFUSED);
    CHECK(device.duty[0] == 0);

    hello.type = SMA_HELLO;
    hello.as.hello.version = 2;
    CHECK(sma_device_receive(&device, SMA_OK, &hello, &reply) == 1);
    CHECK(reply.type == SMA_IDENTIFY && reply.as.identify.version == SMA_PROTOCOL_VERSION);
    CHECK(!answer(30000, 0)); /* another version: still refused */
    s = tick();
    CHECK((s->status & (SMA_STATUS_RESET | SMA_STATUS_REFUSED)) ==
          (SMA_STATUS_RESET | SMA_STATUS_REFUSED));

    hello.as.hello.version = SMA_PROTOCOL_VERSION;
    CHECK(sma_device_receive(&device, SMA_OK, &hello, &reply) == 1);
    CHECK(reply.as.identify.board.max_duty == 50000 && reply.as.identify.board.channels == 2 &&
          reply.as.identify.board.command_timeout_periods == 5 &&
          reply.as.identify.board.high_power_periods == 10 &&
          reply.as.identify.board.sample_rate_hz == 1000);
    s = tick();
    CHECK(!(s->status & SMA_STATUS_RESET));
    CHECK(s->status & SMA_STATUS_TIMEOUT); /* no command yet */
    CHECK(answer(30000, 20000));
    s = tick(); /* closes the period before the command */
    CHECK(s->duty[0] == 0);
    CHECK(device.duty[0] == 30000 && device.duty[1] == 20000);
    s = tick();
    CHECK(s->duty[0] == 30000 && s->duty[1] == 20000 && s->status == 0);

    /* A HELLO starts again from 0, and a bad frame sets REFUSED. */
    sma_device_receive(&device, SMA_OK, &hello, &reply);
    sma_device_receive(&device, SMA_ERR_CRC, &hello, &reply);
    tick();
    CHECK(device.duty[0] == 0 && (device.flags & SMA_STATUS_TIMEOUT));
    CHECK(sample.as.sample.status & SMA_STATUS_REFUSED);
}

static void test_hold_then_timeout(void)
{
    int i;
    start();
    tick();
    CHECK(answer(20000, 10000));
    tick();
    CHECK(device.duty[0] == 20000 && device.flags == 0);
    /* No answer: held for command_timeout_periods (5) periods, then 0. */
    for (i = 1; i <= 5; i++) {
        tick();
        CHECK(device.duty[0] == 20000 && device.flags == SMA_STATUS_HELD);
    }
    tick();
    CHECK(device.duty[0] == 0 && device.duty[1] == 0 && device.flags == SMA_STATUS_TIMEOUT);
    tick();
    CHECK(sample.as.sample.status == SMA_STATUS_TIMEOUT && sample.as.sample.duty[0] == 0);
    /* The next answer resumes. */
    CHECK(answer(1000, 0));
    tick();
    CHECK(device.duty[0] == 1000 && device.flags == 0);
}

static void test_late_stale_future_duplicate(void)
{
    uint16_t answered;
    start();
    tick();
    answered = sample.as.sample.sequence;
    tick(); /* the answer comes one period late */
    CHECK(command(answered, 2, 5000, 0));
    tick();
    CHECK(device.duty[0] == 5000 && device.flags == SMA_STATUS_HELD);
    CHECK(!command(answered, 2, 6000, 0));                               /* a duplicate */
    CHECK(!command((uint16_t)(sample.as.sample.sequence + 1u), 2, 6000, 0)); /* future */
    CHECK(!command((uint16_t)(sample.as.sample.sequence - 6u), 2, 6000, 0)); /* too old */
    CHECK(command((uint16_t)(sample.as.sample.sequence - 1u), 2, 6000, 0));  /* late, newer */
    CHECK(!command(sample.as.sample.sequence, 1, 6000, 0)); /* one channel on a 2-channel */
    CHECK(command(sample.as.sample.sequence, 2, 7000, 0));  /* on time: the newest wins */
    tick();
    CHECK(device.duty[0] == 7000 && device.flags == 0);
    CHECK(sample.as.sample.status & SMA_STATUS_REFUSED);
}

static void test_wrap(void)
{
    long i;
    int held = 0;
    start();
    tick();
    for (i = 0; i < 70000L; i++) {
        if (!answer(1234, 0)) {
            held++;
        }
        tick();
        if (device.flags != 0) {
            held++;
        }
    }
    CHECK(held == 0);
    CHECK(sample.as.sample.sequence == (uint16_t)70000L);
}

static void test_clamp(void)
{
    start();
    tick();
    CHECK(answer(65535, 50000));
    tick();
    CHECK(device.duty[0] == 50000 && device.duty[1] == 50000);
    CHECK(device.flags == SMA_STATUS_DUTY_LIMITED);
    tick();
    CHECK(sample.as.sample.status & SMA_STATUS_DUTY_LIMITED);
}

static void test_high_power(void)
{
    int i;
    start();
    tick();
    /* Above 40000 for 10 periods is allowed; the 11th is cut, on that channel only. */
    for (i = 1; i <= 10; i++) {
        CHECK(answer(45000, 100));
        tick();
        CHECK(device.duty[0] == 45000 && device.flags == 0);
    }
    CHECK(answer(45000, 100));
    tick();
    CHECK(device.duty[0] == 0 && device.duty[1] == 100 && device.flags == SMA_STATUS_HIGH_POWER);
    for (i = 0; i < 20; i++) { /* cut while the command stays high */
        CHECK(answer(45000, 100));
        tick();
        CHECK(device.duty[0] == 0 && (device.flags & SMA_STATUS_HIGH_POWER));
    }
    /* Down to the threshold: the cut ends, the count drains one a period. */
    for (i = 0; i < 4; i++) {
        CHECK(answer(40000, 100));
        tick();
        CHECK(device.duty[0] == 40000 && device.flags == 0);
    }
    /* 4 periods earned back: 4 more periods above, then cut again. */
    for (i = 1; i <= 4; i++) {
        CHECK(answer(45000, 100));
        tick();
        CHECK(device.duty[0] == 45000);
    }
    CHECK(answer(45000, 100));
    tick();
    CHECK(device.duty[0] == 0 && (device.flags & SMA_STATUS_HIGH_POWER));
}

static void test_over_current(void)
{
    uint16_t voltage[2] = {300, 300};
    uint16_t high[2] = {950, 100};
    uint16_t normal[2] = {500, 100};
    int i;
    start();
    tick();
    CHECK(answer(30000, 30000));
    tick();
    CHECK(sma_device_measured(&device, voltage, normal) == 0);
    CHECK(device.duty[0] == 30000);
    CHECK(sma_device_measured(&device, voltage, high) == 1); /* channel 0 cut at once */
    CHECK(device.duty[0] == 0 && device.duty[1] == 30000);
    CHECK(answer(30000, 30000));
    tick();
    CHECK(sample.as.sample.status & SMA_STATUS_OVER_CURRENT);
    CHECK(sample.as.sample.duty[0] == 0 && sample.as.sample.current[0] == 950);
    CHECK(sample.as.sample.voltage[1] == 300);
    CHECK(device.duty[0] == 0 && device.duty[1] == 30000);
    /* A timeout's 0 does not clear the cut ... */
    for (i = 0; i < 7; i++) {
        tick();
    }
    CHECK(device.flags & SMA_STATUS_TIMEOUT);
    CHECK(answer(30000, 30000));
    tick();
    CHECK(device.duty[0] == 0 && (device.flags & SMA_STATUS_OVER_CURRENT));
    /* ... a command of 0 does. */
    CHECK(answer(0, 30000));
    tick();
    CHECK(device.duty[0] == 0 && !(device.flags & SMA_STATUS_OVER_CURRENT));
    CHECK(answer(30000, 30000));
    tick();
    CHECK(device.duty[0] == 30000 && device.flags == 0);
}

static void test_sensor_range_and_readings(void)
{
    uint16_t voltage[2] = {111, 222};
    uint16_t current[2] = {333, 444};
    start();
    sma_device_tick(&device);
    sma_device_sample(&device, 0, &sample);
    CHECK(sample.as.sample.status & SMA_STATUS_SENSOR_RANGE);
    sma_device_tick(&device);
    sma_device_sample(&device, 1023, &sample);
    CHECK(sample.as.sample.status & SMA_STATUS_SENSOR_RANGE);
    sma_device_tick(&device);
    sma_device_sample(&device, 2, &sample);
    CHECK(!(sample.as.sample.status & SMA_STATUS_SENSOR_RANGE));
    /* The readings of a period are in the sample that closes it, then not measured. */
    sma_device_measured(&device, voltage, current);
    tick();
    CHECK(sample.as.sample.voltage[0] == 111 && sample.as.sample.current[1] == 444);
    tick();
    CHECK(sample.as.sample.voltage[0] == SMA_NOT_MEASURED);
}

int main(void)
{
    test_reset_and_greeting();
    test_hold_then_timeout();
    test_late_stale_future_duplicate();
    test_wrap();
    test_clamp();
    test_high_power();
    test_over_current();
    test_sensor_range_and_readings();
    if (failures) {
        fprintf(stderr, "%d of %d checks failed\n", failures, checks);
        return 1;
    }
    printf("%d checks passed\n", checks);
    return 0;
}
