/*
 * The device's side of the protocol and its safety, without hardware (see device.h).
 */
#include "device.h"

static void clear_readings(uint16_t *values)
{
    uint8_t c;
    for (c = 0; c < SMA_MAX_CHANNELS; c++) {
        values[c] = SMA_NOT_MEASURED;
    }
}

void sma_device_init(sma_device *device, const sma_config *config)
{
    uint8_t c;
    device->config = config;
    device->sequence = 0;
    device->sent = 0;
    device->greeted = 0;
    device->have_command = 0;
    device->fresh = 0;
    device->command_sequence = 0;
    device->missed = 0;
    device->refused = 0;
    for (c = 0; c < SMA_MAX_CHANNELS; c++) {
        device->command_duty[c] = 0;
        device->high_power[c] = 0;
        device->high_power_cut[c] = 0;
        device->over_current_cut[c] = 0;
        device->duty[c] = 0;
        device->closed_duty[c] = 0;
    }
    clear_readings(device->voltage);
    clear_readings(device->current);
    clear_readings(device->closed_voltage);
    clear_readings(device->closed_current);
    device->flags = SMA_STATUS_TIMEOUT;
    device->closed_flags = SMA_STATUS_TIMEOUT;
}

void sma_device_identify(const sma_device *device, sma_message *identify)
{
    const sma_config *config = device->config;
    sma_identify *m = &identify->as.identify;
    identify->type = SMA_IDENTIFY;
    m->version = SMA_PROTOCOL_VERSION;
    m->board = config->board;
}

/* Whether a command answering the sample `sequence` is accepted now. */
static int command_accepted(const sma_device *device, const sma_command *command)
{
    uint16_t last_sent = (uint16_t)(device->sequence - 1u);
    uint16_t age = (uint16_t)(last_sent - command->sequence);
    if (!device->greeted || !device->sent || command->channels != device->config->board.channels) {
        return 0;
    }
    /* Not from the future, not older than the hold limit ... */
    if (age > device->config->board.command_timeout_periods) {
        return 0;
    }
    /* ... and newer than the newest accepted one. */
    if (device->have_command) {
        uint16_t ahead = (uint16_t)(command->sequence - device->command_sequence);
        if (ahead == 0 || ahead >= 0x8000u) {
            return 0;
        }
    }
    return 1;
}

int sma_device_receive(sma_device *device, int result, const sma_message *message,
                       sma_message *reply)
{
    if (result == SMA_PENDING) {
        return 0;
    }
    if (result != SMA_OK) {
        device->refused++;
        return 0;
    }
    if (message->type == SMA_HELLO) {
        /* Every HELLO is answered; only one of this version greets. Either way the device
           starts again from duty 0: no command is kept across a HELLO. */
        device->greeted = message->as.hello.version == SMA_PROTOCOL_VERSION;
        if (!device->greeted) {
            device->refused++;
        }
        device->have_command = 0;
        device->fresh = 0;
        sma_device_identify(device, reply);
        return 1;
    }
    if (message->type == SMA_COMMAND && command_accepted(device, &message->as.command)) {
        uint8_t c;
        device->have_command = 1;
        device->fresh = 1;
        device->command_sequence = message->as.command.sequence;
        for (c = 0; c < SMA_MAX_CHANNELS; c++) {
            device->command_duty[c] = message->as.command.duty[c];
        }
        return 0;
    }
    /* A COMMAND out of its window, or a message a device does not take. */
    device->refused++;
    return 0;
}

void sma_device_tick(sma_device *device)
{
    const sma_config *config = device->config;
    uint8_t flags = 0;
    uint8_t c;
    /* Close the period under way. */
    for (c = 0; c < SMA_MAX_CHANNELS; c++) {
        device->closed_duty[c] = device->duty[c];
        device->closed_voltage[c] = device->voltage[c];
        device->closed_current[c] = device->current[c];
    }
    clear_readings(device->voltage);
    clear_readings(device->current);
    device->closed_flags = device->flags;
    /* The command of the new period. */
    if (device->fresh) {
        device->missed = 0;
    } else if (device->missed < 0xFFFFu) {
        device->missed++;
    }
    device->fresh = 0;
    if (!device->have_command || device->missed > config->board.command_timeout_periods) {
        flags |= SMA_STATUS_TIMEOUT;
    } else if (!device->sent ||
               device->command_sequence != (uint16_t)(device->sequence - 1u)) {
        flags |= SMA_STATUS_HELD;
    }
    for (c = 0; c < SMA_MAX_CHANNELS; c++) {
        uint16_t requested = 0;
        uint16_t duty;
        if (c < config->board.channels && !(flags & SMA_STATUS_TIMEOUT)) {
            requested = device->command_duty[c];
        }
        duty = requested;
        if (duty > config->board.max_duty) {
            duty = config->board.max_duty;
            flags |= SMA_STATUS_DUTY_LIMITED;
        }
        if (duty > config->board.high_power_duty) {
            /* The count is of periods driven above the threshold: a cut one is not. */
            if (device->high_power_cut[c]) {
                /* stays cut */
            } else if (device->high_power[c] < config->board.high_power_periods) {
                device->high_power[c]++;
            } else {
                device->high_power_cut[c] = 1;
            }
        } else {
            device->high_power_cut[c] = 0;
            if (device->high_power[c] > 0) {
                device->high_power[c]--;
            }
        }
        if (device->high_power_cut[c]) {
            duty = 0;
            flags |= SMA_STATUS_HIGH_POWER;
        }
        if (device->over_current_cut[c]) {
            /* Only a command of 0 clears it: a timeout's 0 does not. */
            if (!(flags & SMA_STATUS_TIMEOUT) && requested == 0) {
                device->over_current_cut[c] = 0;
            } else {
                duty = 0;
                flags |= SMA_STATUS_OVER_CURRENT;
            }
        }
        device->duty[c] = duty;
    }
    device->flags = flags;
}

void sma_device_sample(sma_device *device, uint16_t position, sma_message *sample)
{
    const sma_config *config = device->config;
    sma_sample *m = &sample->as.sample;
    uint8_t c;
    uint8_t status = device->closed_flags;
    if (position != SMA_NOT_MEASURED &&
        (position < config->position_min || position > config->position_max)) {
        status |= SMA_STATUS_SENSOR_RANGE;
    }
    if (!device->greeted) {
        status |= SMA_STATUS_RESET;
    }
    if (device->refused) {
        status |= SMA_STATUS_REFUSED;
        device->refused = 0;
    }
    sample->type = SMA_SAMPLE;
    m->sequence = device->sequence;
    m->status = status;
    m->position = position;
    m->channels = config->board.channels;
    for (c = 0; c < SMA_MAX_CHANNELS; c++) {
        m->duty[c] = device->closed_duty[c];
        m->voltage[c] = device->closed_voltage[c];
        m->current[c] = device->closed_current[c];
    }
    device->sequence++;
    device->sent = 1;
}

uint8_t sma_device_measured(sma_device *device, const uint16_t *voltage,
                            const uint16_t *current)
{
    const sma_config *config = device->config;
    const uint16_t limit = config->board.overcurrent_counts;
    uint8_t cut = 0;
    uint8_t c;
    for (c = 0; c < config->board.channels; c++) {
        device->voltage[c] = voltage[c];
        device->current[c] = current[c];
        if (current[c] != SMA_NOT_MEASURED && limit != SMA_NOT_MEASURED && current[c] > limit) {
            if (device->duty[c] != 0) {
                cut |= (uint8_t)(1u << c);
            }
            device->over_current_cut[c] = 1;
            device->duty[c] = 0;
            device->flags |= SMA_STATUS_OVER_CURRENT;
        }
    }
    return cut;
}
