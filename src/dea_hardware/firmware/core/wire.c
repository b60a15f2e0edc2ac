/* Frames byte by byte, so that the layout does not depend on the compiler's struct packing. */
#include "dea/wire.h"

#include <string.h>

#include "dea/crc32.h"

#define BODY_SIZE 28U
#define VERSION_OFFSET 4U

static const uint8_t COMMAND_MAGIC[4] = {'D', 'E', 'A', 'C'};
static const uint8_t SAMPLE_MAGIC[4] = {'D', 'E', 'A', 'S'};

static const char *const REASON_NAMES[DEA_DROP_COUNT] = {
    [DEA_ACCEPTED] = "accepted",
    [DEA_DROP_LENGTH] = "length",
    [DEA_DROP_MAGIC] = "magic",
    [DEA_DROP_VERSION] = "version",
    [DEA_DROP_CHECKSUM] = "checksum",
    [DEA_DROP_OUT_OF_ORDER] = "out_of_order",
    [DEA_DROP_SEQUENCE_JUMP] = "sequence_jump",
    [DEA_DROP_FRAMING] = "framing",
    [DEA_DROP_STALE_SESSION] = "stale_session",
    [DEA_DROP_UNCONFIRMED_SESSION] = "unconfirmed_session",
    [DEA_DROP_WRONG_SESSION] = "wrong_session",
    [DEA_DROP_ABOVE_CEILING] = "above_ceiling",
};

const char *dea_drop_reason_name(dea_drop_reason reason)
{
    return (unsigned)reason < DEA_DROP_COUNT ? REASON_NAMES[reason] : "unknown";
}

static void put_u16(uint8_t *at, uint16_t value)
{
    at[0] = (uint8_t)value;
    at[1] = (uint8_t)(value >> 8);
}

static void put_u32(uint8_t *at, uint32_t value)
{
    for (unsigned i = 0; i < 4U; i++) {
        at[i] = (uint8_t)(value >> (8U * i));
    }
}

static void put_u64(uint8_t *at, uint64_t value)
{
    for (unsigned i = 0; i < 8U; i++) {
        at[i] = (uint8_t)(value >> (8U * i));
    }
}

static uint16_t get_u16(const uint8_t *at)
{
    return (uint16_t)(at[0] | (at[1] << 8));
}

static uint32_t get_u32(const uint8_t *at)
{
    uint32_t value = 0;
    for (unsigned i = 0; i < 4U; i++) {
        value |= (uint32_t)at[i] << (8U * i);
    }
    return value;
}

static uint64_t get_u64(const uint8_t *at)
{
    uint64_t value = 0;
    for (unsigned i = 0; i < 8U; i++) {
        value |= (uint64_t)at[i] << (8U * i);
    }
    return value;
}

static void seal(const uint8_t magic[4], uint8_t flags, uint16_t code, uint32_t session,
                 uint32_t peer_session, uint32_t sequence, uint64_t time_ns,
                 uint8_t out[DEA_FRAME_SIZE])
{
    memcpy(out, magic, 4);
    out[4] = DEA_WIRE_VERSION;
    out[5] = flags;
    put_u16(out + 6, code);
    put_u32(out + 8, session);
    put_u32(out + 12, peer_session);
    put_u32(out + 16, sequence);
    put_u64(out + 20, time_ns);
    put_u32(out + BODY_SIZE, dea_crc32(out, BODY_SIZE));
}

void dea_encode_sample(const dea_sample *sample, uint8_t out[DEA_FRAME_SIZE])
{
    uint8_t flags = (uint8_t)((sample->output_enabled ? DEA_FLAG_OUTPUT_ENABLED : 0U) |
                              (sample->adc_rail ? DEA_FLAG_ADC_RAIL : 0U));
    seal(SAMPLE_MAGIC, flags, (uint16_t)sample->adc_code, sample->session,
         sample->peer_session, sample->sequence, sample->time_ns, out);
}

void dea_encode_command(const dea_command *command, uint8_t out[DEA_FRAME_SIZE])
{
    uint8_t flags = command->output_enabled ? DEA_FLAG_OUTPUT_ENABLED : 0U;
    seal(COMMAND_MAGIC, flags, command->dac_code, command->session, command->peer_session,
         command->sequence, command->time_ns, out);
}

dea_drop_reason dea_decode_command(const uint8_t *frame, size_t size, dea_command *out)
{
    /* the magic and the version before the length, so that a version 1 frame (24 bytes)
       counts as what it is (wire.py's order) */
    if (size >= 4U && memcmp(frame, COMMAND_MAGIC, 4) != 0) {
        return DEA_DROP_MAGIC;
    }
    if (size > VERSION_OFFSET && frame[VERSION_OFFSET] != DEA_WIRE_VERSION) {
        return DEA_DROP_VERSION;
    }
    if (size != DEA_FRAME_SIZE) {
        return DEA_DROP_LENGTH;
    }
    if (dea_crc32(frame, BODY_SIZE) != get_u32(frame + BODY_SIZE)) {
        return DEA_DROP_CHECKSUM;
    }
    out->output_enabled = (frame[5] & DEA_FLAG_OUTPUT_ENABLED) != 0U;
    out->dac_code = get_u16(frame + 6);
    out->session = get_u32(frame + 8);
    out->peer_session = get_u32(frame + 12);
    out->sequence = get_u32(frame + 16);
    out->time_ns = get_u64(frame + 20);
    return DEA_ACCEPTED;
}

bool dea_is_newer(uint32_t number, uint32_t last)
{
    uint32_t difference = number - last; /* unsigned: modulo 2^32 */
    return difference != 0U && difference < 0x80000000U;
}
