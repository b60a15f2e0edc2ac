/* SLIP framing (RFC 1055) of the serial link, as dea_hardware/wire.py's slip_encode and
   SlipDecoder: END, the frame with END and ESC escaped, END. */
#ifndef DEA_SLIP_H
#define DEA_SLIP_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#include "dea/wire.h"

#define DEA_SLIP_END 0xC0U
#define DEA_SLIP_ESC 0xDBU
#define DEA_SLIP_ESC_END 0xDCU
#define DEA_SLIP_ESC_ESC 0xDDU
/* a frame longer than this is dropped: a lost END cannot grow a frame forever */
#define DEA_SLIP_MAX_FRAME (4U * DEA_FRAME_SIZE)
/* the most an encoded frame of `size` bytes takes */
#define DEA_SLIP_ENCODED_MAX(size) (2U * (size) + 2U)

typedef struct {
    uint8_t buffer[DEA_SLIP_MAX_FRAME + 1U];
    size_t size;
    bool escaped;
    bool broken;
    bool complete; /* buffer holds the frame the last call returned */
    uint32_t bad_frames; /* dropped for a bad escape or for length */
} dea_slip_decoder;

/* `frame` encoded into `out` (room for DEA_SLIP_ENCODED_MAX(size) bytes); its length. */
size_t dea_slip_encode(const uint8_t *frame, size_t size, uint8_t *out);

void dea_slip_decoder_init(dea_slip_decoder *decoder);

/* Feed one byte; true when it completes a frame, then at decoder->buffer, decoder->size bytes
   long (valid until the next call). */
bool dea_slip_feed(dea_slip_decoder *decoder, uint8_t byte);

#endif
