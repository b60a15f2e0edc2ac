#include "dea/slip.h"

#include <string.h>

size_t dea_slip_encode(const uint8_t *frame, size_t size, uint8_t *out)
{
    size_t n = 0;
    out[n++] = DEA_SLIP_END;
    for (size_t i = 0; i < size; i++) {
        if (frame[i] == DEA_SLIP_END) {
            out[n++] = DEA_SLIP_ESC;
            out[n++] = DEA_SLIP_ESC_END;
        } else if (frame[i] == DEA_SLIP_ESC) {
            out[n++] = DEA_SLIP_ESC;
            out[n++] = DEA_SLIP_ESC_ESC;
        } else {
            out[n++] = frame[i];
        }
    }
    out[n++] = DEA_SLIP_END;
    return n;
}

void dea_slip_decoder_init(dea_slip_decoder *decoder)
{
    memset(decoder, 0, sizeof *decoder);
}

bool dea_slip_feed(dea_slip_decoder *d, uint8_t byte)
{
    if (d->complete) { /* the frame returned by the last call is gone now */
        d->size = 0U;
        d->complete = false;
    }
    if (byte == DEA_SLIP_END) {
        if (d->broken) {
            d->bad_frames++;
        } else if (d->size > 0U) {
            d->complete = true;
        }
        if (!d->complete) {
            d->size = 0U;
        }
        d->escaped = d->broken = false;
        return d->complete;
    }
    if (d->broken) {
        return false;
    }
    if (d->escaped) {
        d->escaped = false;
        if (byte == DEA_SLIP_ESC_END) {
            byte = DEA_SLIP_END;
        } else if (byte == DEA_SLIP_ESC_ESC) {
            byte = DEA_SLIP_ESC;
        } else {
            d->broken = true;
            return false;
        }
    } else if (byte == DEA_SLIP_ESC) {
        d->escaped = true;
        return false;
    }
    d->buffer[d->size++] = byte; /* room for one past the limit: then it is broken */
    if (d->size > DEA_SLIP_MAX_FRAME) {
        d->broken = true;
        d->size = 0U; /* what it held is dropped with it */
    }
    return false;
}
