#include "dea/device_loop.h"

#include <string.h>

#define READ_CHUNK 64U

uint32_t dea_next_boot_session(uint32_t stored)
{
    uint32_t next = stored + 1U; /* modulo 2^32 */
    return next == DEA_NO_SESSION ? 1U : next;
}

bool dea_device_loop_boot(dea_device_loop *loop, const dea_hal *hal, uint16_t zero_code,
                          uint16_t dac_top, uint16_t ceiling, uint64_t watchdog_ns)
{
    memset(loop, 0, sizeof *loop);
    loop->hal = hal;
    hal->dac_write(hal->context, zero_code);
    dea_slip_decoder_init(&loop->slip);
    uint32_t session = dea_next_boot_session(hal->boot_counter_load(hal->context));
    /* stored before the first sample: a reset after it boots newer, never as this boot */
    hal->boot_counter_store(hal->context, session);
    return dea_device_init(&loop->device, session, zero_code, dac_top, ceiling, watchdog_ns);
}

static void read_link(dea_device_loop *loop)
{
    const dea_hal *hal = loop->hal;
    uint8_t chunk[READ_CHUNK];
    size_t size;
    while ((size = hal->link_read(hal->context, chunk, sizeof chunk)) > 0U) {
        for (size_t i = 0; i < size; i++) {
            uint32_t bad = loop->slip.bad_frames;
            if (dea_slip_feed(&loop->slip, chunk[i])) {
                (void)dea_device_command(&loop->device, loop->slip.buffer, loop->slip.size,
                                         hal->now_ns(hal->context));
            } else if (loop->slip.bad_frames != bad) {
                loop->device.receiver.drops[DEA_DROP_FRAMING]++;
            }
        }
    }
}

void dea_device_loop_poll(dea_device_loop *loop)
{
    const dea_hal *hal = loop->hal;
    read_link(loop);
    uint64_t now = hal->now_ns(hal->context);
    dea_device_advance(&loop->device, now);
    if (hal->sample_due(hal->context)) {
        bool at_rail = false;
        int16_t code = hal->adc_read(hal->context, &at_rail);
        uint8_t frame[DEA_FRAME_SIZE];
        uint8_t encoded[DEA_SLIP_ENCODED_MAX(DEA_FRAME_SIZE)];
        dea_device_sample(&loop->device, code, at_rail, now, frame);
        hal->link_write(hal->context, encoded, dea_slip_encode(frame, sizeof frame, encoded));
    }
    hal->dac_write(hal->context, loop->device.dac_code);
    hal->watchdog_kick(hal->context);
}
