/* The device's main loop over a fake board (a HAL of in-memory fakes), with cmocka. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "dea/device_loop.h"
#include "dea/slip.h"
#include "dea/wire.h"

#define HOST 7U
#define ZERO 0U
#define TOP 65535U
#define CEILING 26214U
#define MS 1000000ULL

typedef struct {
    uint64_t now;
    bool due;
    uint16_t dac;
    unsigned dac_writes;
    int16_t adc;
    uint8_t rx[2048];
    size_t rx_size, rx_read;
    uint8_t tx[4096];
    size_t tx_size;
    uint32_t boot_counter;
    unsigned kicks;
} board;

static uint64_t now_ns(void *c) { return ((board *)c)->now; }
static bool sample_due(void *c)
{
    board *b = c;
    bool due = b->due;
    b->due = false;
    return due;
}
static void dac_write(void *c, uint16_t code)
{
    ((board *)c)->dac = code;
    ((board *)c)->dac_writes++;
}
static int16_t adc_read(void *c, bool *at_rail)
{
    *at_rail = false;
    return ((board *)c)->adc;
}
static size_t link_read(void *c, uint8_t *buffer, size_t capacity)
{
    board *b = c;
    size_t n = b->rx_size - b->rx_read;
    n = n < capacity ? n : capacity;
    memcpy(buffer, b->rx + b->rx_read, n);
    b->rx_read += n;
    return n;
}
static void link_write(void *c, const uint8_t *bytes, size_t size)
{
    board *b = c;
    assert_true(b->tx_size + size <= sizeof b->tx);
    memcpy(b->tx + b->tx_size, bytes, size);
    b->tx_size += size;
}
static uint32_t boot_counter_load(void *c) { return ((board *)c)->boot_counter; }
static void boot_counter_store(void *c, uint32_t value) { ((board *)c)->boot_counter = value; }
static void watchdog_kick(void *c) { ((board *)c)->kicks++; }

static dea_hal hal_of(board *b)
{
    dea_hal hal = {b, now_ns, sample_due, dac_write, adc_read, link_read, link_write,
                   boot_counter_load, boot_counter_store, watchdog_kick};
    return hal;
}

/* the host's command, SLIP-framed, onto the board's link */
static void receive(board *b, uint16_t code, uint32_t sequence, uint32_t device_session)
{
    dea_command command = {code, sequence, 0U, true, HOST, device_session};
    uint8_t frame[DEA_FRAME_SIZE];
    dea_encode_command(&command, frame);
    b->rx_size += dea_slip_encode(frame, sizeof frame, b->rx + b->rx_size);
}

static void test_boot_takes_the_next_session_and_stores_it_first(void **state)
{
    (void)state;
    assert_int_equal(dea_next_boot_session(41U), 42U);
    assert_int_equal(dea_next_boot_session(0xFFFFFFFFU), 1U); /* never 0 */
    board b = {.boot_counter = 41U, .dac = 1234U};
    dea_hal hal = hal_of(&b);
    dea_device_loop loop;
    assert_true(dea_device_loop_boot(&loop, &hal, ZERO, TOP, CEILING, DEA_DEFAULT_WATCHDOG_NS));
    assert_int_equal(b.boot_counter, 42U);
    assert_int_equal(loop.device.receiver.session, 42U);
    assert_int_equal(b.dac, ZERO);
    assert_false(dea_device_loop_boot(&loop, &hal, ZERO, TOP, TOP, 0U)); /* no watchdog */
    assert_int_equal(b.dac, ZERO);
}

static void test_commands_drive_the_dac_and_each_tick_sends_one_sample(void **state)
{
    (void)state;
    board b = {.boot_counter = 9U, .adc = -77};
    dea_hal hal = hal_of(&b);
    dea_device_loop loop;
    assert_true(dea_device_loop_boot(&loop, &hal, ZERO, TOP, CEILING, DEA_DEFAULT_WATCHDOG_NS));
    for (uint32_t sequence = 1U; sequence <= 3U; sequence++) {
        receive(&b, 20000U, sequence, 10U);
    }
    b.now = 1U * MS;
    dea_device_loop_poll(&loop);
    assert_int_equal(b.dac, 20000U);
    assert_int_equal(b.tx_size, 0U); /* no tick, no sample */
    b.due = true;
    dea_device_loop_poll(&loop);
    assert_int_equal(b.kicks, 2U);
    dea_slip_decoder decoder;
    dea_slip_decoder_init(&decoder);
    unsigned frames = 0;
    for (size_t i = 0; i < b.tx_size; i++) {
        if (dea_slip_feed(&decoder, b.tx[i])) {
            frames++;
            assert_int_equal(decoder.size, DEA_FRAME_SIZE);
            assert_memory_equal(decoder.buffer, "DEAS", 4);
            assert_int_equal((int16_t)(decoder.buffer[6] | (decoder.buffer[7] << 8)), -77);
            assert_int_equal(decoder.buffer[8], 10U);  /* its boot session */
            assert_int_equal(decoder.buffer[12], HOST); /* the host it obeys */
        }
    }
    assert_int_equal(frames, 1U);
}

static void test_the_watchdog_brings_the_dac_to_zero_volts_on_the_next_pass(void **state)
{
    (void)state;
    board b = {0};
    dea_hal hal = hal_of(&b);
    dea_device_loop loop;
    assert_true(dea_device_loop_boot(&loop, &hal, ZERO, TOP, CEILING, DEA_DEFAULT_WATCHDOG_NS));
    for (uint32_t sequence = 1U; sequence <= 3U; sequence++) {
        receive(&b, 20000U, sequence, 1U);
    }
    dea_device_loop_poll(&loop);
    assert_int_equal(b.dac, 20000U);
    b.now = 50U * MS + 1U;
    dea_device_loop_poll(&loop);
    assert_int_equal(b.dac, ZERO);
}

static void test_junk_on_the_link_is_counted_as_framing_and_obeys_nothing(void **state)
{
    (void)state;
    board b = {0};
    dea_hal hal = hal_of(&b);
    dea_device_loop loop;
    assert_true(dea_device_loop_boot(&loop, &hal, ZERO, TOP, CEILING, DEA_DEFAULT_WATCHDOG_NS));
    const uint8_t junk[] = {DEA_SLIP_END, DEA_SLIP_ESC, 0x01U, DEA_SLIP_END, 0x55U, DEA_SLIP_END};
    memcpy(b.rx, junk, sizeof junk);
    b.rx_size = sizeof junk;
    dea_device_loop_poll(&loop);
    assert_int_equal(loop.device.receiver.drops[DEA_DROP_FRAMING], 1U);
    assert_int_equal(loop.device.receiver.drops[DEA_DROP_LENGTH], 1U); /* the 1-byte frame */
    assert_int_equal(b.dac, ZERO);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_boot_takes_the_next_session_and_stores_it_first),
        cmocka_unit_test(test_commands_drive_the_dac_and_each_tick_sends_one_sample),
        cmocka_unit_test(test_the_watchdog_brings_the_dac_to_zero_volts_on_the_next_pass),
        cmocka_unit_test(test_junk_on_the_link_is_counted_as_framing_and_obeys_nothing),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
