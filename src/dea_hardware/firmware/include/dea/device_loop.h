/*
 * The device's main loop over a board's HAL, on a serial link (SLIP framing): commands in as
 * they come, one sample out per tick of the sample timer, the DAC written from the device's
 * rules (device.h) on every pass, the hardware watchdog kicked on every pass.
 */
#ifndef DEA_DEVICE_LOOP_H
#define DEA_DEVICE_LOOP_H

#include <stdbool.h>
#include <stdint.h>

#include "dea/device.h"
#include "dea/hal.h"
#include "dea/slip.h"

typedef struct {
    const dea_hal *hal;
    dea_device device;
    dea_slip_decoder slip;
} dea_device_loop;

/* The session after the boot counter `stored`: +1, never 0 (0 means no session). */
uint32_t dea_next_boot_session(uint32_t stored);

/* Boot: the next session from the boot counter (stored back before anything is sent), the DAC
   at the code of 0 V. False (the DAC still written 0 V) if the device's limits are refused. */
bool dea_device_loop_boot(dea_device_loop *loop, const dea_hal *hal, uint16_t zero_code,
                          uint16_t dac_top, uint16_t ceiling, uint64_t watchdog_ns);

/* One pass: the link's bytes, the watchdog, a sample if one is due, the DAC, the kick. */
void dea_device_loop_poll(dea_device_loop *loop);

#endif
