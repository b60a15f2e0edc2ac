/*
 * The device's rules, apart from any board: which commands it obeys, and its own safety.
 *
 * - Commands only for this boot (peer_session), in session and in sequence (the session
 *   filter), each dropped frame counted by reason.
 * - A DAC code above the device's own ceiling is refused and the output goes to 0 V at once
 *   (the host's limits failed); it does not feed the watchdog.
 * - 0 V (the DAC code of 0 V) while the output-enable flag is clear, and once no valid command
 *   has come for the watchdog's time: the host or the link died, and only the device can then
 *   discharge the actuator. The watchdog runs from boot.
 *
 * Times are the device's clock in ns since it started. No heap; the caller owns the struct.
 */
#ifndef DEA_DEVICE_H
#define DEA_DEVICE_H

#include <stdbool.h>
#include <stdint.h>

#include "dea/session_filter.h"
#include "dea/wire.h"

#define DEA_DEFAULT_WATCHDOG_NS 50000000ULL /* 50 ms */

typedef struct {
    uint32_t session; /* this boot's: a boot counter kept in non-volatile storage, never 0 */
    uint32_t drops[DEA_DROP_COUNT];
    uint32_t accepted;
    dea_session_filter hosts;
} dea_command_receiver;

typedef struct {
    uint16_t zero_code; /* the DAC code of 0 V */
    uint16_t ceiling;   /* the highest DAC code obeyed */
    uint64_t watchdog_ns;
    uint16_t dac_code; /* what the DAC outputs */
    bool output_enabled;
    bool ever_driven; /* a command has driven the output above 0 V since boot */
    bool has_command;
    uint64_t command_time_ns; /* when the last valid command came */
    uint32_t commands;        /* applied */
    uint32_t samples;
    uint32_t sample_sequence;
    dea_command last_command;
    dea_command_receiver receiver;
} dea_device;

/* The receiver of the device booted as `session`; false (nothing set) for session 0. */
bool dea_command_receiver_init(dea_command_receiver *receiver, uint32_t session);

/* The command in `frame` into `out` if it is to be obeyed (DEA_ACCEPTED), else why not
   (counted in receiver->drops). */
dea_drop_reason dea_command_receiver_receive(dea_command_receiver *receiver, const uint8_t *frame,
                                             size_t size, dea_command *out);

/* The host session whose commands are accepted (0: none yet), echoed in samples. */
uint32_t dea_command_receiver_host_session(const dea_command_receiver *receiver);

/* The device at boot, output disabled at the code of 0 V. False (nothing set) for session 0,
   a ceiling outside [zero_code, dac_top] or a watchdog of 0. */
bool dea_device_init(dea_device *device, uint32_t session, uint16_t zero_code, uint16_t dac_top,
                     uint16_t ceiling, uint64_t watchdog_ns);

/* The watchdog at `now_ns`: 0 V once no valid command has come for watchdog_ns. */
void dea_device_advance(dea_device *device, uint64_t now_ns);

/* When the watchdog drives 0 V unless a valid command comes (UINT64_MAX: the output is off). */
uint64_t dea_device_watchdog_deadline(const dea_device *device);

/* Apply a command frame that came at `now_ns` (a bad one is dropped and counted). */
dea_drop_reason dea_device_command(dea_device *device, const uint8_t *frame, size_t size,
                                   uint64_t now_ns);

/* The sample frame of the reading `adc_code` taken at `now_ns`, into `out`. */
void dea_device_sample(dea_device *device, int16_t adc_code, bool adc_rail, uint64_t now_ns,
                       uint8_t out[DEA_FRAME_SIZE]);

/* Whether the amplifier is driven above 0 V. */
bool dea_device_output_on(const dea_device *device);

#endif
