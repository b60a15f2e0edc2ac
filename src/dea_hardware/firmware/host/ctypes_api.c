/* What the host's Python (ctypes) needs besides the core's own functions: the sizes of the
   core's structs, to allocate them, and their counters, without mirroring their layout. */
#include <stddef.h>
#include <stdint.h>

#include "dea/device.h"
#include "dea/slip.h"

size_t dea_command_receiver_size(void);
uint32_t dea_command_receiver_drops(const dea_command_receiver *receiver, dea_drop_reason reason);
uint32_t dea_command_receiver_accepted(const dea_command_receiver *receiver);
size_t dea_slip_decoder_size(void);
const uint8_t *dea_slip_decoder_frame(const dea_slip_decoder *decoder, size_t *size);
uint32_t dea_slip_decoder_bad_frames(const dea_slip_decoder *decoder);

size_t dea_command_receiver_size(void)
{
    return sizeof(dea_command_receiver);
}

uint32_t dea_command_receiver_drops(const dea_command_receiver *receiver, dea_drop_reason reason)
{
    return (unsigned)reason < DEA_DROP_COUNT ? receiver->drops[reason] : 0U;
}

uint32_t dea_command_receiver_accepted(const dea_command_receiver *receiver)
{
    return receiver->accepted;
}

size_t dea_slip_decoder_size(void)
{
    return sizeof(dea_slip_decoder);
}

const uint8_t *dea_slip_decoder_frame(const dea_slip_decoder *decoder, size_t *size)
{
    *size = decoder->size;
    return decoder->buffer;
}

uint32_t dea_slip_decoder_bad_frames(const dea_slip_decoder *decoder)
{
    return decoder->bad_frames;
}
