/* cablescaffold firmware core: CRCs, frame building and the byte-at-a-time frame parser.
 *
 * The parser keeps a window of the bytes since a candidate start marker (0xA5). A length
 * byte above CS_MAX_PAYLOAD or a bad CRC rejects the candidate (counted) and the window is
 * scanned again from the next 0xA5 inside it, so a frame that starts inside garbage or inside
 * a broken frame is still found; bytes outside every candidate count as garbage. The window
 * never holds more than one whole frame (it is checked at every byte), so it never overflows.
 * The algorithm is the one of cablescaffold.protocol.FrameParser (a test compares them).
 */
#include <string.h>

#include "cs_internal.h"

/* CRC-16/CCITT-FALSE a byte at a time without a table: the 8 steps of the bitwise algorithm
 * folded into shifts and xors (x = top byte ^ data; x ^= x >> 4; crc = crc << 8 ^ x << 12 ^
 * x << 5 ^ x), written on bytes so that an 8-bit CPU needs no 16-bit shifts: about 20 AVR
 * cycles a byte (the bitwise loop: ~100). */
uint16_t cs_crc16(uint16_t crc, const uint8_t *p, size_t n)
{
    uint8_t hi = (uint8_t)(crc >> 8), lo = (uint8_t)(crc & 0xFFu);
    size_t i;
    for (i = 0; i < n; i++) {
        uint8_t x = (uint8_t)(hi ^ p[i]);
        x = (uint8_t)(x ^ (x >> 4));
        hi = (uint8_t)(lo ^ (uint8_t)(x << 4) ^ (uint8_t)(x >> 3));
        lo = (uint8_t)((uint8_t)(x << 5) ^ x);
    }
    return (uint16_t)(((uint16_t)hi << 8) | lo);
}

/* CRC-32 (IEEE, reflected 0xEDB88320) a byte at a time: the 256-entry table's entry for a
 * byte is the xor of the entries of its two nibbles (the CRC is linear), so two 16-entry
 * tables (128 bytes) replace it, and the only shift is by whole bytes. */
static const uint32_t crc32_lo[16] = { /* T[n] */
    0x00000000u, 0x77073096u, 0xEE0E612Cu, 0x990951BAu, 0x076DC419u, 0x706AF48Fu,
    0xE963A535u, 0x9E6495A3u, 0x0EDB8832u, 0x79DCB8A4u, 0xE0D5E91Eu, 0x97D2D988u,
    0x09B64C2Bu, 0x7EB17CBDu, 0xE7B82D07u, 0x90BF1D91u,
};
static const uint32_t crc32_hi[16] = { /* T[n << 4] */
    0x00000000u, 0x1DB71064u, 0x3B6E20C8u, 0x26D930ACu, 0x76DC4190u, 0x6B6B51F4u,
    0x4DB26158u, 0x5005713Cu, 0xEDB88320u, 0xF00F9344u, 0xD6D6A3E8u, 0xCB61B38Cu,
    0x9B64C2B0u, 0x86D3D2D4u, 0xA00AE278u, 0xBDBDF21Cu,
};

uint32_t cs_crc32_update(uint32_t crc, const uint8_t *p, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        uint8_t x = (uint8_t)((uint8_t)(crc & 0xFFu) ^ p[i]);
        crc = (crc >> 8) ^ crc32_lo[x & 0x0Fu] ^ crc32_hi[x >> 4];
    }
    return crc;
}

uint8_t cs_frame_build(uint8_t *out, uint8_t id, uint8_t seq, const uint8_t *payload,
                       uint8_t len)
{
    uint16_t crc;
    out[0] = (uint8_t)CS_FRAME_START;
    out[1] = len;
    out[2] = seq;
    out[3] = id;
    if (len > 0u) {
        memcpy(out + 4, payload, len);
    }
    crc = cs_crc16(0xFFFFu, out + 1, (size_t)len + 3u);
    out[4u + len] = (uint8_t)(crc & 0xFFu);
    out[5u + len] = (uint8_t)(crc >> 8);
    return (uint8_t)(len + CS_FRAME_OVERHEAD);
}

void cs_parser_reset(cs_parser_t *p)
{
    p->n = 0;
}

/* drop the candidate: keep the window from the next start marker at or after start */
static void resync(cs_core_t *c, uint8_t start)
{
    cs_parser_t *p = &c->parser;
    uint8_t j;
    for (j = start; j < p->n; j++) {
        if (p->buf[j] == CS_FRAME_START) {
            break;
        }
    }
    c->ms.rx_garbage += (uint32_t)(j - start);
    if (j >= p->n) {
        p->n = 0;
    } else {
        memmove(p->buf, p->buf + j, (size_t)(p->n - j));
        p->n = (uint8_t)(p->n - j);
    }
}

static void scan(cs_core_t *c)
{
    cs_parser_t *p = &c->parser;
    while (p->n >= 2u) {
        uint8_t total;
        uint16_t crc;
        if (p->buf[1] > CS_MAX_PAYLOAD) {
            c->ms.rx_bad_len++;
            resync(c, 1);
            continue;
        }
        total = (uint8_t)(p->buf[1] + CS_FRAME_OVERHEAD);
        if (p->n < total) {
            return;
        }
        crc = cs_crc16(0xFFFFu, p->buf + 1, (size_t)total - 3u);
        if ((uint8_t)(crc & 0xFFu) != p->buf[total - 2u]
            || (uint8_t)(crc >> 8) != p->buf[total - 1u]) {
            c->ms.rx_bad_crc++;
            resync(c, 1);
            continue;
        }
        cs_core_deliver(c, p->buf + 1);
        resync(c, total);
    }
}

void cs_parser_feed(cs_core_t *c, uint8_t b)
{
    cs_parser_t *p = &c->parser;
    if (p->n == 0u) {
        if (b == CS_FRAME_START) {
            p->buf[0] = b;
            p->n = 1;
        } else {
            c->ms.rx_garbage++;
        }
        return;
    }
    p->buf[p->n++] = b; /* n < total <= CS_MAX_FRAME here: scan() ran at every byte */
    scan(c);
}
