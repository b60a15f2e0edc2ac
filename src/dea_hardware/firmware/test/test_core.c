/* Unit tests of the portable core (cmocka), built with the sanitizers by `make firmware`. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "dea/crc32.h"
#include "dea/device.h"
#include "dea/session_filter.h"
#include "dea/slip.h"
#include "dea/wire.h"

#define SESSION 900000U
#define HOST 7U
#define ZERO 0U
#define TOP 65535U
#define CEILING 26214U /* 4.0 kV at 1 kV/V over 0-10 V */
#define MS 1000000ULL

static void test_crc32_is_zlibs(void **state)
{
    (void)state;
    /* zlib.crc32(b"123456789") and zlib.crc32(b"") */
    const uint8_t check[] = "123456789";
    assert_int_equal(dea_crc32(check, 9), 0xCBF43926U);
    assert_int_equal(dea_crc32(check, 0), 0U);
}

static void command_frame(uint8_t out[DEA_FRAME_SIZE], uint16_t code, uint32_t sequence,
                          bool enabled, uint32_t session, uint32_t peer)
{
    dea_command command = {code, sequence, 123456789ULL, enabled, session, peer};
    dea_encode_command(&command, out);
}

static void test_a_command_decodes_to_what_was_encoded(void **state)
{
    (void)state;
    uint8_t frame[DEA_FRAME_SIZE];
    command_frame(frame, 40000U, 0xFFFFFFFFU, true, HOST, SESSION);
    dea_command decoded;
    assert_int_equal(dea_decode_command(frame, sizeof frame, &decoded), DEA_ACCEPTED);
    assert_int_equal(decoded.dac_code, 40000U);
    assert_int_equal(decoded.sequence, 0xFFFFFFFFU);
    assert_true(decoded.time_ns == 123456789ULL);
    assert_true(decoded.output_enabled);
    assert_int_equal(decoded.session, HOST);
    assert_int_equal(decoded.peer_session, SESSION);
}

static void test_bad_frames_are_dropped_by_reason(void **state)
{
    (void)state;
    uint8_t frame[DEA_FRAME_SIZE];
    dea_command decoded;
    command_frame(frame, 1U, 1U, true, HOST, SESSION);
    assert_int_equal(dea_decode_command(frame, 31, &decoded), DEA_DROP_LENGTH);
    assert_int_equal(dea_decode_command(frame, 3, &decoded), DEA_DROP_LENGTH);
    frame[10] ^= 0x01U;
    assert_int_equal(dea_decode_command(frame, sizeof frame, &decoded), DEA_DROP_CHECKSUM);
    frame[4] = 1U; /* a version 1 frame is counted as such, whatever its length */
    assert_int_equal(dea_decode_command(frame, 24, &decoded), DEA_DROP_VERSION);
    frame[0] = 'X';
    assert_int_equal(dea_decode_command(frame, sizeof frame, &decoded), DEA_DROP_MAGIC);
    assert_string_equal(dea_drop_reason_name(DEA_DROP_MAGIC), "magic");
    assert_string_equal(dea_drop_reason_name(DEA_DROP_COUNT), "unknown");
}

static void test_serial_numbers_wrap(void **state)
{
    (void)state;
    assert_true(dea_is_newer(0U, 0xFFFFFFFFU));
    assert_false(dea_is_newer(5U, 5U));
    assert_false(dea_is_newer(0x80000000U, 0U)); /* exactly 2^31 apart: neither */
    assert_false(dea_is_newer(4U, 5U));
}

static void test_a_new_session_is_adopted_on_its_third_frame_in_sequence(void **state)
{
    (void)state;
    dea_session_filter filter;
    assert_false(dea_session_filter_init(&filter, 0U, false));
    assert_true(dea_session_filter_init(&filter, DEA_CONFIRMATIONS, false));
    assert_int_equal(dea_session_filter_check(&filter, 0U, 1U), DEA_DROP_WRONG_SESSION);
    assert_int_equal(dea_session_filter_check(&filter, HOST, 1U), DEA_DROP_UNCONFIRMED_SESSION);
    assert_int_equal(dea_session_filter_check(&filter, HOST, 2U), DEA_DROP_UNCONFIRMED_SESSION);
    assert_int_equal(dea_session_filter_check(&filter, HOST, 3U), DEA_ACCEPTED);
    assert_int_equal(dea_session_filter_check(&filter, HOST, 3U), DEA_DROP_OUT_OF_ORDER);
    assert_int_equal(dea_session_filter_check(&filter, HOST, 4U + DEA_SEQUENCE_WINDOW),
                     DEA_DROP_SEQUENCE_JUMP);
    assert_int_equal(dea_session_filter_check(&filter, HOST, 4U), DEA_ACCEPTED);
    assert_int_equal(dea_session_filter_check(&filter, HOST - 1U, 5U), DEA_DROP_STALE_SESSION);
    assert_int_equal(filter.adopted, 1U);
}

static void test_slip_round_trips_a_frame_with_both_escapes(void **state)
{
    (void)state;
    uint8_t frame[DEA_FRAME_SIZE];
    memset(frame, DEA_SLIP_END, 16);
    memset(frame + 16, DEA_SLIP_ESC, 16);
    uint8_t encoded[DEA_SLIP_ENCODED_MAX(DEA_FRAME_SIZE)];
    size_t size = dea_slip_encode(frame, sizeof frame, encoded);
    assert_int_equal(size, DEA_SLIP_ENCODED_MAX(DEA_FRAME_SIZE));
    dea_slip_decoder decoder;
    dea_slip_decoder_init(&decoder);
    for (size_t i = 0; i + 1 < size; i++) {
        assert_false(dea_slip_feed(&decoder, encoded[i]));
    }
    assert_true(dea_slip_feed(&decoder, encoded[size - 1]));
    assert_int_equal(decoder.size, DEA_FRAME_SIZE);
    assert_memory_equal(decoder.buffer, frame, DEA_FRAME_SIZE);
    assert_false(dea_slip_feed(&decoder, DEA_SLIP_END)); /* an empty frame is none */
    assert_int_equal(decoder.size, 0U);
}

static void test_slip_drops_a_bad_escape_and_an_endless_frame(void **state)
{
    (void)state;
    dea_slip_decoder decoder;
    dea_slip_decoder_init(&decoder);
    assert_false(dea_slip_feed(&decoder, DEA_SLIP_ESC));
    assert_false(dea_slip_feed(&decoder, 0x01U));
    assert_false(dea_slip_feed(&decoder, DEA_SLIP_END));
    assert_int_equal(decoder.bad_frames, 1U);
    for (unsigned i = 0; i < 10U * DEA_SLIP_MAX_FRAME; i++) {
        assert_false(dea_slip_feed(&decoder, 0x55U));
    }
    assert_false(dea_slip_feed(&decoder, DEA_SLIP_END));
    assert_int_equal(decoder.bad_frames, 2U);
}

/* the host's three frames that adopt its session, then `code` */
static void drive(dea_device *device, uint16_t code, uint64_t now)
{
    uint8_t frame[DEA_FRAME_SIZE];
    for (uint32_t sequence = 1U; sequence <= 3U; sequence++) {
        command_frame(frame, code, sequence, true, HOST, SESSION);
        (void)dea_device_command(device, frame, sizeof frame, now);
    }
}

static void test_the_device_boots_at_zero_volts_and_obeys_its_host(void **state)
{
    (void)state;
    dea_device device;
    assert_false(dea_device_init(&device, 0U, ZERO, TOP, CEILING, 50U * MS));
    assert_false(dea_device_init(&device, SESSION, 100U, TOP, 99U, 50U * MS));
    assert_true(dea_device_init(&device, SESSION, ZERO, TOP, CEILING, DEA_DEFAULT_WATCHDOG_NS));
    assert_false(dea_device_output_on(&device));
    assert_true(dea_device_watchdog_deadline(&device) == UINT64_MAX);
    drive(&device, 20000U, 10U * MS);
    assert_true(dea_device_output_on(&device));
    assert_int_equal(device.dac_code, 20000U);
    assert_int_equal(device.commands, 1U);
    assert_int_equal(device.receiver.drops[DEA_DROP_UNCONFIRMED_SESSION], 2U);
    uint8_t sample[DEA_FRAME_SIZE];
    dea_device_sample(&device, -5, false, 11U * MS, sample);
    assert_int_equal(sample[12] | (sample[13] << 8), HOST); /* it echoes the host's session */
}

static void test_the_watchdog_drives_zero_volts_after_50_ms_without_a_command(void **state)
{
    (void)state;
    dea_device device;
    assert_true(dea_device_init(&device, SESSION, ZERO, TOP, CEILING, DEA_DEFAULT_WATCHDOG_NS));
    drive(&device, 20000U, 10U * MS);
    dea_device_advance(&device, 60U * MS);
    assert_true(dea_device_output_on(&device)); /* 50 ms exactly: still on */
    dea_device_advance(&device, 60U * MS + 1U);
    assert_false(dea_device_output_on(&device));
    assert_int_equal(device.dac_code, ZERO);
}

static void test_above_the_ceiling_is_zero_volts_at_once_and_feeds_no_watchdog(void **state)
{
    (void)state;
    dea_device device;
    assert_true(dea_device_init(&device, SESSION, ZERO, TOP, CEILING, DEA_DEFAULT_WATCHDOG_NS));
    drive(&device, 20000U, 10U * MS);
    uint8_t frame[DEA_FRAME_SIZE];
    command_frame(frame, CEILING + 1U, 4U, true, HOST, SESSION);
    assert_int_equal(dea_device_command(&device, frame, sizeof frame, 20U * MS),
                     DEA_DROP_ABOVE_CEILING);
    assert_false(dea_device_output_on(&device));
    assert_true(device.command_time_ns == 10U * MS);
    assert_int_equal(device.receiver.drops[DEA_DROP_ABOVE_CEILING], 1U);
    command_frame(frame, 1000U, 5U, false, HOST, SESSION); /* output disabled: 0 V */
    assert_int_equal(dea_device_command(&device, frame, sizeof frame, 21U * MS), DEA_ACCEPTED);
    assert_int_equal(device.dac_code, ZERO);
    command_frame(frame, 1000U, 6U, true, HOST, SESSION + 1U); /* for another boot */
    assert_int_equal(dea_device_command(&device, frame, sizeof frame, 22U * MS),
                     DEA_DROP_WRONG_SESSION);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crc32_is_zlibs),
        cmocka_unit_test(test_a_command_decodes_to_what_was_encoded),
        cmocka_unit_test(test_bad_frames_are_dropped_by_reason),
        cmocka_unit_test(test_serial_numbers_wrap),
        cmocka_unit_test(test_a_new_session_is_adopted_on_its_third_frame_in_sequence),
        cmocka_unit_test(test_slip_round_trips_a_frame_with_both_escapes),
        cmocka_unit_test(test_slip_drops_a_bad_escape_and_an_endless_frame),
        cmocka_unit_test(test_the_device_boots_at_zero_volts_and_obeys_its_host),
        cmocka_unit_test(test_the_watchdog_drives_zero_volts_after_50_ms_without_a_command),
        cmocka_unit_test(test_above_the_ceiling_is_zero_volts_at_once_and_feeds_no_watchdog),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
