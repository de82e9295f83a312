/* cablescaffold firmware core: inverse kinematics, the on-board MOVE (trapezoid), the PI.
 * Single precision throughout (the ATmega2560 has no double). */
#include <math.h>

#include "cs_internal.h"

/* l_i = |anchor_i - (p + R(theta) c_i)| (docs/conventions.md) */
void cs_ik(const cs_config_t *cfg, const float pose[3], float l[CS_FW_CABLES])
{
    cs_ik_cs(cfg, pose, cosf(pose[2]), sinf(pose[2]), l);
}

void cs_ik_cs(const cs_config_t *cfg, const float pose[3], float c, float s,
              float l[CS_FW_CABLES])
{
    float rot[CS_FW_CABLES][2];
    cs_ik_rotate(cfg, c, s, rot);
    cs_ik_rot(cfg, pose, rot, l);
}

void cs_ik_rotate(const cs_config_t *cfg, float c, float s, float rot[CS_FW_CABLES][2])
{
    uint8_t i;
    for (i = 0; i < CS_FW_CABLES; i++) {
        const cs_msg_config_cable_t *k = &cfg->cable[i];
        rot[i][0] = c * k->attach[0] - s * k->attach[1];
        rot[i][1] = s * k->attach[0] + c * k->attach[1];
    }
}

float cs_ik_one(const cs_config_t *cfg, const float pose[3], const float rot[2], uint8_t i)
{
    const cs_msg_config_cable_t *k = &cfg->cable[i];
    float dx = k->anchor[0] - (pose[0] + rot[0]);
    float dy = k->anchor[1] - (pose[1] + rot[1]);
    return sqrtf(dx * dx + dy * dy);
}

void cs_ik_rot(const cs_config_t *cfg, const float pose[3],
               float rot[CS_FW_CABLES][2], float l[CS_FW_CABLES])
{
    uint8_t i;
    for (i = 0; i < CS_FW_CABLES; i++) {
        l[i] = cs_ik_one(cfg, pose, rot[i], i);
    }
}

/* the path stays within every cord's range: point j of the ends and 7 points between */
uint8_t cs_plan_point_ok(const cs_config_t *cfg, const cs_plan_t *plan, uint8_t j)
{
    float pose[3], l[CS_FW_CABLES];
    float s = plan->dist * (float)j / 8.0f;
    uint8_t i;
    pose[0] = plan->p0[0] + s * plan->dir[0];
    pose[1] = plan->p0[1] + s * plan->dir[1];
    pose[2] = plan->p0[2] + s * plan->slope;
    if (j == 8u) {
        pose[0] = plan->goal[0];
        pose[1] = plan->goal[1];
        pose[2] = plan->goal[2];
    }
    cs_ik(cfg, pose, l);
    for (i = 0; i < CS_FW_CABLES; i++) {
        if (!(l[i] >= cfg->cable[i].l_min && l[i] <= cfg->cable[i].l_max)) {
            return 0;
        }
    }
    return 1;
}

/* The MOVE as trajectory/shapes.py LineTrajectory with a trapezoid (profiles.py
 * _trapezoid_phases): along the translation distance D with theta = theta0 + s dtheta / D;
 * angular limits, when given, slow the common profile (v <= omega D / |dtheta|, likewise
 * a); a rotation in place runs the profile on theta with omega_max, alpha_max (required).
 * Returns an error code; field: the MOVE field at fault. */
uint8_t cs_plan_profile(const cs_config_t *cfg, const float p0[3], const cs_msg_move_t *m,
                        cs_plan_t *plan, uint8_t *field)
{
    const cs_msg_config_rig_t *r = &cfg->rig;
    float dx = m->x - p0[0];
    float dy = m->y - p0[1];
    float dth = m->theta - p0[2];
    float dist = sqrtf(dx * dx + dy * dy);
    float v = m->v_max;
    float a = m->a_max;
    float length;
    *field = CS_FIELD_NONE;
    if (m->v_max > r->v_limit) {
        *field = 3;
    } else if (m->a_max > r->a_limit) {
        *field = 4;
    } else if (m->omega_max > r->omega_limit) {
        *field = 5;
    } else if (m->alpha_max > r->alpha_limit) {
        *field = 6;
    }
    if (*field != CS_FIELD_NONE) {
        return CS_ERR_BAD_VALUE;
    }
    if (dist > 0.0f) {
        length = dist;
        if (dth != 0.0f) {
            float ratio = dist / fabsf(dth);
            if (m->omega_max > 0.0f && m->omega_max * ratio < v) {
                v = m->omega_max * ratio;
            }
            if (m->alpha_max > 0.0f && m->alpha_max * ratio < a) {
                a = m->alpha_max * ratio;
            }
        }
    } else if (dth != 0.0f) {
        if (!(m->omega_max > 0.0f)) {
            *field = 5;
            return CS_ERR_BAD_VALUE;
        }
        if (!(m->alpha_max > 0.0f)) {
            *field = 6;
            return CS_ERR_BAD_VALUE;
        }
        length = fabsf(dth);
        v = m->omega_max;
        a = m->alpha_max;
    } else {
        length = 0.0f;
    }
    plan->p0[0] = p0[0];
    plan->p0[1] = p0[1];
    plan->p0[2] = p0[2];
    plan->goal[0] = m->x;
    plan->goal[1] = m->y;
    plan->goal[2] = m->theta;
    plan->dist = length;
    plan->a = a;
    if (length > 0.0f) {
        plan->dir[0] = dx / length;
        plan->dir[1] = dy / length;
        plan->slope = dth / length;
        if (length >= v * v / a) {
            plan->t_acc = v / a;
            plan->t_cruise = length / v - plan->t_acc;
            if (plan->t_cruise < 0.0f) {
                plan->t_cruise = 0.0f;
            }
        } else { /* triangular */
            plan->t_acc = sqrtf(length / a);
            plan->t_cruise = 0.0f;
        }
    } else {
        plan->dir[0] = plan->dir[1] = plan->slope = 0.0f;
        plan->t_acc = plan->t_cruise = 0.0f;
    }
    plan->t_total = plan->t_acc + plan->t_cruise + plan->t_acc;
    plan->v1 = a * plan->t_acc;
    plan->s1 = plan->t_acc * (plan->t_acc * (a / 2.0f));
    plan->s2 = plan->s1 + plan->t_cruise * plan->v1;
    return CS_ERR_OK;
}

/* pose at profile time tau (clamped: the goal from t_total on); the phases as
 * profiles.py _eval_phases: s = s0 + tau' (v0 + tau' a0 / 2) from each phase's start */
void cs_plan_eval(const cs_plan_t *p, float tau, float pose[3])
{
    float s;
    if (tau >= p->t_total) {
        pose[0] = p->goal[0];
        pose[1] = p->goal[1];
        pose[2] = p->goal[2];
        return;
    }
    if (tau < 0.0f) {
        tau = 0.0f;
    }
    if (tau < p->t_acc) {
        s = tau * (tau * (p->a / 2.0f));
    } else if (tau < p->t_acc + p->t_cruise) {
        s = p->s1 + (tau - p->t_acc) * p->v1;
    } else {
        float t = tau - (p->t_acc + p->t_cruise);
        s = p->s2 + t * (p->v1 + t * (-p->a / 2.0f));
    }
    pose[0] = p->p0[0] + s * p->dir[0];
    pose[1] = p->p0[1] + s * p->dir[1];
    pose[2] = p->p0[2] + s * p->slope;
}

/* nearest integer, halves to even (numpy's rint); |u| <= 32767. lrintf rounds in the current
 * rounding mode, round-to-nearest-even by default (C99; avr-libc's lrint rounds halves to
 * even too): one library call instead of floorf, a subtraction and two compares. */
int16_t cs_round_half_even(float u)
{
    return (int16_t)lrintf(u);
}

/* the PI law (cs_internal.h's cs_pi_law, inlined where the tick runs it) as a function, for
 * the host build's unit tests */
int16_t cs_pi_step(float kp, float ki, float levels, float e, float ff, float *integ)
{
    return cs_pi_law(kp, ki, levels, e, ff, integ);
}
