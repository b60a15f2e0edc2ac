/* CRC-32 (IEEE 802.3, reflected, as zlib.crc32): the wire protocol's checksum. */
#ifndef DEA_CRC32_H
#define DEA_CRC32_H

#include <stddef.h>
#include <stdint.h>

/* The CRC-32 of `size` bytes at `data` (zlib.crc32(data) in Python). */
uint32_t dea_crc32(const uint8_t *data, size_t size);

#endif
