#include "dea/device.h"

#include <string.h>

bool dea_command_receiver_init(dea_command_receiver *receiver, uint32_t session)
{
    if (session == DEA_NO_SESSION) {
        return false;
    }
    memset(receiver, 0, sizeof *receiver);
    receiver->session = session;
    return dea_session_filter_init(&receiver->hosts, DEA_CONFIRMATIONS, false);
}

static dea_drop_reason count(dea_command_receiver *receiver, dea_drop_reason reason)
{
    if (reason != DEA_ACCEPTED && (unsigned)reason < DEA_DROP_COUNT) {
        receiver->drops[reason]++;
    }
    return reason;
}

dea_drop_reason dea_command_receiver_receive(dea_command_receiver *receiver, const uint8_t *frame,
                                             size_t size, dea_command *out)
{
    dea_command command;
    dea_drop_reason reason = dea_decode_command(frame, size, &command);
    if (reason != DEA_ACCEPTED) {
        return count(receiver, reason);
    }
    if (command.peer_session != receiver->session) {
        return count(receiver, DEA_DROP_WRONG_SESSION);
    }
    reason = dea_session_filter_check(&receiver->hosts, command.session, command.sequence);
    if (reason != DEA_ACCEPTED) {
        return count(receiver, reason);
    }
    receiver->accepted++;
    *out = command;
    return DEA_ACCEPTED;
}

uint32_t dea_command_receiver_host_session(const dea_command_receiver *receiver)
{
    return receiver->hosts.has_session ? receiver->hosts.session : DEA_NO_SESSION;
}

bool dea_device_init(dea_device *device, uint32_t session, uint16_t zero_code, uint16_t dac_top,
                     uint16_t ceiling, uint64_t watchdog_ns)
{
    if (session == DEA_NO_SESSION || ceiling < zero_code || ceiling > dac_top ||
        watchdog_ns == 0U) {
        return false;
    }
    memset(device, 0, sizeof *device);
    device->zero_code = zero_code;
    device->ceiling = ceiling;
    device->watchdog_ns = watchdog_ns;
    device->dac_code = zero_code;
    return dea_command_receiver_init(&device->receiver, session);
}

static void drive_zero(dea_device *device)
{
    device->dac_code = device->zero_code;
    device->output_enabled = false;
}

uint64_t dea_device_watchdog_deadline(const dea_device *device)
{
    if (!device->output_enabled) {
        return UINT64_MAX;
    }
    /* enabled implies a command came; a deadline past the clock's range never comes */
    uint64_t deadline = device->command_time_ns + device->watchdog_ns;
    return deadline < device->command_time_ns ? UINT64_MAX : deadline;
}

void dea_device_advance(dea_device *device, uint64_t now_ns)
{
    if (device->output_enabled && now_ns > dea_device_watchdog_deadline(device)) {
        drive_zero(device);
    }
}

dea_drop_reason dea_device_command(dea_device *device, const uint8_t *frame, size_t size,
                                   uint64_t now_ns)
{
    dea_command command;
    dea_drop_reason reason = dea_command_receiver_receive(&device->receiver, frame, size, &command);
    if (reason != DEA_ACCEPTED) {
        return reason;
    }
    dea_device_advance(device, now_ns); /* the old output up to the instant the new one came */
    if (command.output_enabled && command.dac_code > device->ceiling) {
        /* the host's limits failed (a wrong scaling, a bug): discharge, and do not count it as
           a command, so that the watchdog keeps running */
        device->receiver.drops[DEA_DROP_ABOVE_CEILING]++;
        drive_zero(device);
        return DEA_DROP_ABOVE_CEILING;
    }
    device->commands++;
    device->last_command = command;
    device->has_command = true;
    device->command_time_ns = now_ns;
    if (command.output_enabled) {
        device->dac_code = command.dac_code;
        device->output_enabled = true;
        device->ever_driven = device->ever_driven || command.dac_code > device->zero_code;
    } else {
        drive_zero(device);
    }
    return DEA_ACCEPTED;
}

void dea_device_sample(dea_device *device, int16_t adc_code, bool adc_rail, uint64_t now_ns,
                       uint8_t out[DEA_FRAME_SIZE])
{
    dea_device_advance(device, now_ns);
    device->samples++;
    device->sample_sequence++; /* wraps modulo 2^32, as the protocol's numbers do */
    dea_sample sample = {
        .adc_code = adc_code,
        .sequence = device->sample_sequence,
        .time_ns = now_ns,
        .output_enabled = device->output_enabled,
        .adc_rail = adc_rail,
        .session = device->receiver.session,
        .peer_session = dea_command_receiver_host_session(&device->receiver),
    };
    dea_encode_sample(&sample, out);
}

bool dea_device_output_on(const dea_device *device)
{
    return device->output_enabled && device->dac_code != device->zero_code;
}
