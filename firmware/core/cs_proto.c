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

uint16_t cs_crc16(uint16_t crc, const uint8_t *p, size_t n)
{
    size_t i;
    uint8_t k;
    for (i = 0; i < n; i++) {
        crc = (uint16_t)(crc ^ ((uint16_t)p[i] << 8));
        for (k = 0; k < 8u; k++) {
            if (crc & 0x8000u) {
                crc = (uint16_t)((uint16_t)(crc << 1) ^ 0x1021u);
            } else {
                crc = (uint16_t)(crc << 1);
            }
        }
    }
    return crc;
}

uint32_t cs_crc32_update(uint32_t crc, const uint8_t *p, size_t n)
{
    size_t i;
    uint8_t k;
    for (i = 0; i < n; i++) {
        crc ^= p[i];
        for (k = 0; k < 8u; k++) {
            crc = (crc & 1u) ? ((crc >> 1) ^ 0xEDB88320u) : (crc >> 1);
        }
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
