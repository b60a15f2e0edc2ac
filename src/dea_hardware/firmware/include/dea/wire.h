/*
 * The device side of the wire protocol, version 2 (dea_hardware/wire.py has the layout):
 * 32-byte frames, little-endian, CRC-32 of bytes 0-27 at 28-31.
 *
 *   0 magic "DEAC" (command) / "DEAS" (sample)   4 version (2)   5 flags   6 code (16 bits)
 *   8 session   12 peer_session   16 sequence   20 time (ns, 64 bits)   28 CRC-32
 *
 * No heap, no I/O: the caller owns every buffer.
 */
#ifndef DEA_WIRE_H
#define DEA_WIRE_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

#define DEA_WIRE_VERSION 2U
#define DEA_FRAME_SIZE 32U
#define DEA_FLAG_OUTPUT_ENABLED 0x01U
#define DEA_FLAG_ADC_RAIL 0x02U
#define DEA_NO_SESSION 0U

/* Why a received frame was dropped; the names are wire.py's DropReason values. */
typedef enum {
    DEA_ACCEPTED = 0,
    DEA_DROP_LENGTH,
    DEA_DROP_MAGIC,
    DEA_DROP_VERSION,
    DEA_DROP_CHECKSUM,
    DEA_DROP_OUT_OF_ORDER,
    DEA_DROP_SEQUENCE_JUMP,
    DEA_DROP_FRAMING,
    DEA_DROP_STALE_SESSION,
    DEA_DROP_UNCONFIRMED_SESSION,
    DEA_DROP_WRONG_SESSION,
    DEA_DROP_ABOVE_CEILING,
    DEA_DROP_COUNT /* the number of values, not a reason */
} dea_drop_reason;

/* What the host asks the device to output. */
typedef struct {
    uint16_t dac_code;
    uint32_t sequence;
    uint64_t time_ns; /* host time, for latency only */
    bool output_enabled;
    uint32_t session;      /* the host's */
    uint32_t peer_session; /* the device boot session it is meant for */
} dea_command;

/* What the device measured. */
typedef struct {
    int16_t adc_code;
    uint32_t sequence;
    uint64_t time_ns; /* device time of the sample since it started */
    bool output_enabled;
    bool adc_rail;
    uint32_t session;      /* the device's boot session */
    uint32_t peer_session; /* the host session whose commands it accepts (0: none) */
} dea_sample;

/* wire.py's DropReason value of `reason` ("length", "magic", ...; "accepted" for none). */
const char *dea_drop_reason_name(dea_drop_reason reason);

/* The command frame at `frame` (`size` bytes) into `out`, or why it must be dropped. */
dea_drop_reason dea_decode_command(const uint8_t *frame, size_t size, dea_command *out);

/* The 32-byte frame of `sample` into `out`. */
void dea_encode_sample(const dea_sample *sample, uint8_t out[DEA_FRAME_SIZE]);

/* The 32-byte frame of `command` into `out` (the host's side, for tests and tools). */
void dea_encode_command(const dea_command *command, uint8_t out[DEA_FRAME_SIZE]);

/* Whether `number` follows `last`, modulo 2^32 (RFC 1982 serial numbers). */
bool dea_is_newer(uint32_t number, uint32_t last);

#endif
