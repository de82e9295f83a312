/* cablescaffold firmware core: the definition of cs_core_t (allocate one statically).
 *
 * Ownership, so that the control interrupt (cs_core_tick) and the main loop (cs_core_rx,
 * cs_core_tx, cs_core_poll) never write the same field:
 *   - main loop only: the parser, the receive queue, the reply slots and the transmit cursor,
 *     the staged configuration, the main-loop counters (cs_stats_main_t), the CRC checker;
 *   - tick only: everything in cs_ctl_t (state machine, reference, queue, controllers), the
 *     telemetry slots' contents and head, the tick counters (cs_stats_tick_t);
 *   - handed over: the mailbox (one request at a time, flag CS_MB_POSTED written by the main
 *     loop after the request, CS_MB_DONE by the tick after the result, each store after a
 *     compiler barrier), the telemetry ring (head written by tick, tail by the main loop;
 *     8-bit indices, atomic on the AVR), and three 8-bit request flags (estop, crc fault,
 *     frames seen for the heartbeat).
 * The active configuration is written only by the tick when it executes a CONFIG_COMMIT that
 * the main loop posted (and waits for), so the main loop may read it at any other time.
 */
#ifndef CS_CORE_IMPL_H
#define CS_CORE_IMPL_H

#include "cs_core.h"
#include "cs_protocol_gen.h"

#if CS_PROTO_CABLES != CS_FW_CABLES
#error "protocol table and cs_core.h disagree on the cable count"
#endif

#define CS_RX_FRAMES 2u    /* complete frames waiting for cs_core_poll */
#define CS_REPLY_SLOTS 3u  /* replies waiting for cs_core_tx */
#define CS_REPLY_FRAME (CS_LEN_STATUS_REPLY + CS_FRAME_OVERHEAD) /* largest reply */
#define CS_TLM_SLOTS 4u    /* telemetry frames waiting for cs_core_tx (power of two) */
#define CS_TLM_FRAME (CS_LEN_TELEMETRY + CS_FRAME_OVERHEAD)

#if defined(__GNUC__)
#define CS_BARRIER() __asm__ __volatile__("" ::: "memory")
#else
#define CS_BARRIER() do { } while (0)
#endif

/* the configuration: exactly what the CONFIG messages decode into */
typedef struct {
    cs_msg_config_rig_t rig;
    cs_msg_config_cable_t cable[CS_FW_CABLES];
} cs_config_t;

/* a planned MOVE: a straight line in (x, y) with theta carried by the same normalised
 * trapezoid (trajectory/shapes.py LineTrajectory), or a rotation in place */
typedef struct {
    float p0[3];        /* start pose */
    float goal[3];
    float dir[2];       /* d(x, y)/ds */
    float slope;        /* d theta / ds */
    float dist;         /* profile length (m, or rad for a rotation in place) */
    float a;            /* profile acceleration */
    float t_acc, t_cruise, t_total; /* s: phase boundaries 0, t_acc, t_acc + t_cruise */
    float v1;           /* cruise (peak) speed, a * t_acc */
    float s1, s2;       /* path parameter at the end of the first and second phases */
} cs_plan_t;

typedef struct {
    float ref[CS_FW_CABLES]; /* counts from home */
    float ff[CS_FW_CABLES];  /* feed-forward, PWM levels */
} cs_point_t;

/* what the tick reports for STATUS (a consistent snapshot, taken in the tick) */
typedef struct {
    uint8_t state, fault, fault_cable, stop_cause, flags, queue;
    uint16_t latched;
    uint32_t tick;
    uint32_t tlm_dropped, underruns, heartbeat_losses, encoder_events;
} cs_snapshot_t;

#define CS_MB_FREE 0u
#define CS_MB_POSTED 1u
#define CS_MB_DONE 2u

typedef struct {
    volatile uint8_t flag;
    uint8_t id, seq;
    union {
        cs_msg_home_t home;
        cs_msg_arm_t arm;
        cs_plan_t plan;
        cs_msg_stream_points_t stream;
        uint32_t crc; /* CONFIG_COMMIT: the staged configuration's CRC-32 */
    } req;
    /* result (tick) */
    uint8_t code, field, cable, state;
    cs_snapshot_t snap;
} cs_mailbox_t;

typedef struct { /* written by the tick only */
    uint8_t state;
    uint8_t fault, fault_cable, stop_cause;
    uint16_t latched;
    uint8_t configured, homed, pose_valid;
    uint8_t source;          /* CS_SRC_*: what MOVING / STOPPING follows */
    uint8_t have_counts;     /* last_counts valid */
    uint8_t stop_to_disarm;  /* the ramp ends DISARMED (heartbeat lost) */
    uint8_t stream_end;      /* the last popped point ended the stream */
    uint32_t active_crc;
    cs_config_t active;
    float dt;                /* 1 / rate */
    uint32_t hb_ticks;       /* heartbeat timeout, ticks */
    uint32_t hb_count;       /* ticks since the last frame */
    uint8_t hb_seen;         /* last value of rx_alive seen */
    /* geometry and reference */
    float l_home[CS_FW_CABLES];     /* IK lengths at HOME */
    int32_t home_counts[CS_FW_CABLES];
    int32_t last_counts[CS_FW_CABLES];
    float pose[3];                  /* reference pose (when pose_valid) */
    float ref[CS_FW_CABLES];        /* reference, counts from home */
    float prev_ref[CS_FW_CABLES];   /* reference of the previous tick */
    float vel[CS_FW_CABLES];        /* reference step of the last tick, counts */
    float ff[CS_FW_CABLES];         /* feed-forward, levels */
    float integ[CS_FW_CABLES];      /* sum of the count errors */
    /* MOVE */
    cs_plan_t plan;
    uint32_t move_k;                /* ticks since the MOVE started */
    float tau;                      /* profile time while stopping */
    /* category-1 stop */
    float stop_f, stop_df;
    float stop_vel[CS_FW_CABLES];   /* counts per tick at the stop's start (streams) */
    /* stream queue */
    cs_point_t q[CS_QUEUE_POINTS];
    uint8_t q_head, q_count, q_end_flag;
    uint32_t q_tick;                /* tick of the point at the head */
    /* outputs */
    int16_t pwm[CS_FW_CABLES];
    uint8_t enable;
} cs_ctl_t;

#define CS_SRC_NONE 0u
#define CS_SRC_MOVE 1u
#define CS_SRC_STREAM 2u

typedef struct { /* written by the main loop only */
    uint32_t rx_frames, rx_bad_crc, rx_bad_len, rx_garbage, rx_unknown, rx_bad_size;
    uint32_t rx_seq_gap, rx_dropped, tx_dropped, refused;
} cs_stats_main_t;

typedef struct { /* written by the tick only */
    uint32_t tick;
    uint32_t tlm_dropped, underruns, heartbeat_losses, encoder_events;
} cs_stats_tick_t;

typedef struct {
    uint8_t buf[CS_MAX_FRAME]; /* bytes since a candidate start marker */
    uint8_t n;
} cs_parser_t;

typedef struct {
    uint8_t len, seq, id;
    uint8_t payload[CS_MAX_PAYLOAD];
} cs_rx_frame_t;

struct cs_core {
    uint32_t build_id;
    /* main loop */
    cs_parser_t parser;
    uint8_t have_seq, last_seq;
    cs_rx_frame_t rxq[CS_RX_FRAMES];
    uint8_t rxq_head, rxq_count;
    uint8_t reply[CS_REPLY_SLOTS][CS_REPLY_FRAME];
    uint8_t reply_len[CS_REPLY_SLOTS];
    uint8_t reply_head, reply_count;
    uint8_t tx_kind, tx_pos;            /* frame being sent: 0 none, 1 reply, 2 telemetry */
    cs_config_t staged;
    uint8_t staged_mask;                /* bit i: cable i staged; bit 7: rig staged */
    uint32_t main_crc;                  /* CRC-32 of the active configuration (main's copy) */
    uint8_t main_cfg;                   /* a configuration is active (main's copy) */
    uint8_t crc_step;                   /* periodic check of the active configuration */
    uint32_t crc_acc;
    cs_stats_main_t ms;
    /* handed over */
    cs_mailbox_t mb;
    volatile uint8_t rx_alive;          /* good frames seen, mod 256 (heartbeat) */
    volatile uint8_t estop_req;
    volatile uint8_t crc_fault_req;
    uint8_t tlm[CS_TLM_SLOTS][CS_TLM_FRAME];
    volatile uint8_t tlm_head, tlm_tail; /* free-running, mod 256 */
    /* tick */
    uint8_t tlm_seq;
    uint16_t tlm_div;
    cs_ctl_t ctl;
    cs_stats_tick_t ts;
};

#endif /* CS_CORE_IMPL_H */
