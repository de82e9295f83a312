/* cablescaffold firmware core: functions shared between the core's files (and exposed to the
 * host build for unit tests). Not part of the hardware layer's interface (cs_core.h). */
#ifndef CS_INTERNAL_H
#define CS_INTERNAL_H

#include <math.h>
#include <string.h>

#include "cs_core_impl.h"

/* CRC-16/CCITT-FALSE: poly 0x1021, start with 0xFFFF; "123456789" -> 0x29B1 */
uint16_t cs_crc16(uint16_t crc, const uint8_t *p, size_t n);
/* CRC-32 (IEEE, reflected 0xEDB88320): start with 0xFFFFFFFF, xor 0xFFFFFFFF at the end */
uint32_t cs_crc32_update(uint32_t crc, const uint8_t *p, size_t n);

/* whole frame (start, len, seq, id, payload, crc) into out; returns its length */
uint8_t cs_frame_build(uint8_t *out, uint8_t id, uint8_t seq, const uint8_t *payload,
                       uint8_t len);
/* the byte-at-a-time parser; complete frames go to cs_core_deliver */
void cs_parser_reset(cs_parser_t *p);
void cs_parser_feed(cs_core_t *c, uint8_t b);
void cs_core_deliver(cs_core_t *c, const uint8_t *body); /* body: len seq id payload */

/* configuration: full check of a staged configuration (mask: see staged_mask); returns an
 * error code (CS_ERR_OK) and the offending field and cable */
uint8_t cs_config_validate(const cs_config_t *cfg, uint8_t mask, uint8_t *field,
                           uint8_t *cable);
uint32_t cs_config_crc(const cs_config_t *cfg);
/* the tick's units of a (validated) configuration */
void cs_config_derive(const cs_config_t *cfg, cs_derived_t *d);
/* commit a configuration directly (host build's configure(): the same checks and effect as
 * CONFIG_COMMIT in DISARMED); returns an error code */
uint8_t cs_config_apply(cs_core_t *c, const cs_config_t *cfg, uint8_t *field, uint8_t *cable);

/* kinematics, reference and control, single precision */
void cs_ik(const cs_config_t *cfg, const float pose[3], float l[CS_FW_CABLES]);
/* the same with cos and sin of pose[2] given (c, s): cs_ik(cfg, pose, l) is
 * cs_ik_cs(cfg, pose, cosf(pose[2]), sinf(pose[2]), l) */
void cs_ik_cs(const cs_config_t *cfg, const float pose[3], float c, float s,
              float l[CS_FW_CABLES]);
/* the attachments rotated by theta (cos c, sin s): R(theta) c_i */
void cs_ik_rotate(const cs_config_t *cfg, float c, float s, float rot[CS_FW_CABLES][2]);
/* the IK with them: cs_ik_cs(cfg, pose, c, s, l) is cs_ik_rotate then cs_ik_rot */
void cs_ik_rot(const cs_config_t *cfg, const float pose[3],
               float rot[CS_FW_CABLES][2], float l[CS_FW_CABLES]); /* rot: read only */
/* one cord of cs_ik_rot: l_i with R(theta) c_i given */
float cs_ik_one(const cs_config_t *cfg, const float pose[3], const float rot[2], uint8_t i);
/* the MOVE's plan: cs_plan_profile (limits and trapezoid) then the path's range at
 * CS_PLAN_POINTS points (cs_plan_point_ok, j = 0..8: the ends and 7 between); the main loop
 * checks one point per cs_core_poll */
#define CS_PLAN_POINTS 9u
uint8_t cs_plan_profile(const cs_config_t *cfg, const float p0[3], const cs_msg_move_t *m,
                        cs_plan_t *plan, uint8_t *field);
uint8_t cs_plan_point_ok(const cs_config_t *cfg, const cs_plan_t *plan, uint8_t j);
void cs_plan_eval(const cs_plan_t *plan, float tau, float pose[3]);
int16_t cs_round_half_even(float u);
/* the MOVE's knot interval (ticks) at a control rate: a knot every tick up to CS_KNOT_HZ_MAX,
 * knots at CS_KNOT_HZ_FAST or below at faster rates (the main loop's share of the CPU: see
 * cs_knot_m) */
#define CS_KNOT_HZ_MAX 200.0f
#define CS_KNOT_HZ_FAST 125.0f
uint8_t cs_knot_m(float rate_hz);
/* the tension-held cable: the back-EMF (counts per tick) the current's direction estimate
 * must clear (cs_core.c, controllers) */
#define CS_TENSION_SIGN_COUNTS 4.0f
#define CS_K_NONE 0xFFFFFFFFu /* cs_ctl_t.end_k: not known yet */
int16_t cs_pi_step(float kp, float ki, float levels, float e, float ff, float *integ);

/* Order of non-NaN floats as signed integers (sign-magnitude to two's complement; -0 and +0
 * equal): a compare in a few instructions instead of a soft-float call on the AVR, exactly
 * the float comparison for non-NaN values (a NaN with its sign bit clear orders above every
 * number, with it set below). */
static inline int32_t cs_fkey(float x)
{
    uint32_t u;
    memcpy(&u, &x, sizeof u);
    return (u & 0x80000000u) ? -(int32_t)(u & 0x7FFFFFFFu) : (int32_t)u;
}

#if defined(__GNUC__)
#define CS_ALWAYS_INLINE __attribute__((always_inline))
#else
#define CS_ALWAYS_INLINE
#endif

/* The paper's PI in PWM levels per count, the law of control/controller.py (mode 0):
 * u_try = kp e + ki (integ + e) + ff; integrate unless that pushes further into saturation
 * (conditional integration); u = kp e + ki integ + ff, clamped to +-levels, rounded to a
 * level. e = reference counts - counts (positive: cord too long, wind in).
 * Evaluated with the fewest soft-float operations and the same result bit for bit: kp e once;
 * when it integrates, u is u_try (the same expression with the new integ); ff added only when
 * non-zero (x + 0 = x; the sign of a zero does not survive the rounding); the compares on
 * the floats' bits (cs_fkey). */
static inline CS_ALWAYS_INLINE int16_t cs_pi_law(float kp, float ki, float levels, float e,
                                                 float ff, float *integ)
{
    float pe = kp * e;
    float ie = *integ + e;
    float u = pe + ki * ie;
    uint32_t ffb;
    int32_t ke = cs_fkey(e);
    int32_t kl = cs_fkey(levels);
    int32_t ku;
    memcpy(&ffb, &ff, sizeof ffb);
    if ((ffb << 1) != 0u) {
        u = u + ff;
    }
    ku = cs_fkey(u);
    if (!((ku > kl && ke > 0) || (ku < -kl && ke < 0))) {
        *integ = ie;
    } else {
        u = pe + ki * *integ;
        if ((ffb << 1) != 0u) {
            u = u + ff;
        }
        ku = cs_fkey(u);
    }
    if (ku > kl) {
        u = levels;
    } else if (ku < -kl) {
        u = -levels;
    }
    return (int16_t)lrintf(u);
}

#endif /* CS_INTERNAL_H */
