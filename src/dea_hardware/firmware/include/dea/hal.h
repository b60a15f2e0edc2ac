/*
 * What the core needs of a board: the board's HAL, one struct of functions (a board fills it
 * with its own, a test with fakes). Every function returns at once: nothing here waits.
 */
#ifndef DEA_HAL_H
#define DEA_HAL_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

typedef struct {
    void *context; /* passed to every function */
    /* the device's clock: ns since the device started */
    uint64_t (*now_ns)(void *context);
    /* whether the hardware sample timer has fired since the last call (and forget it) */
    bool (*sample_due)(void *context);
    /* the DAC's output code (the amplifier's input) */
    void (*dac_write)(void *context, uint16_t code);
    /* the ADC's reading of the laser, and whether it is at a rail */
    int16_t (*adc_read)(void *context, bool *at_rail);
    /* the link's bytes received since the last call, at most `capacity`; how many */
    size_t (*link_read)(void *context, uint8_t *buffer, size_t capacity);
    /* send `size` bytes on the link */
    void (*link_write)(void *context, const uint8_t *bytes, size_t size);
    /* the boot counter in non-volatile storage (0 if never written) */
    uint32_t (*boot_counter_load)(void *context);
    void (*boot_counter_store)(void *context, uint32_t value);
    /* the hardware watchdog: the board resets unless this comes in time */
    void (*watchdog_kick)(void *context);
} dea_hal;

#endif
