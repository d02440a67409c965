/* The board's side of docs/board-protocol.md; see protocol.h. */
#include "protocol.h"

uint16_t rb_crc16(const uint8_t *data, size_t len)
{
    uint16_t crc = 0xFFFF;
    for (size_t i = 0; i < len; i++) {
        crc ^= (uint16_t)data[i] << 8;
        for (uint8_t bit = 0; bit < 8; bit++)
            crc = (crc & 0x8000) ? (uint16_t)((crc << 1) ^ 0x1021) : (uint16_t)(crc << 1);
    }
    return crc;
}

size_t rb_cobs_encode(const uint8_t *data, size_t len, uint8_t *out)
{
    size_t code_at = 0, n = 1;
    uint8_t code = 1;
    for (size_t i = 0; i < len; i++) {
        if (data[i] == 0) {
            out[code_at] = code;
            code_at = n++;
            code = 1;
        } else {
            out[n++] = data[i];
            if (++code == 0xFF) {
                out[code_at] = code;
                code_at = n++;
                code = 1;
            }
        }
    }
    out[code_at] = code;
    out[n++] = 0;
    return n;
}

int rb_cobs_decode(const uint8_t *data, size_t len, uint8_t *out, size_t cap)
{
    size_t i = 0, n = 0;
    while (i < len) {
        size_t code = data[i];
        if (code == 0 || i + code > len)
            return -1;
        for (size_t k = i + 1; k < i + code; k++) {
            if (n == cap)
                return -1;
            out[n++] = data[k];
        }
        i += code;
        /* A code under 0xFF stands for a zero, except at the very end. */
        if (code < 0xFF && i < len) {
            if (n == cap)
                return -1;
            out[n++] = 0;
        }
    }
    return (int)n;
}

void rb_init(rb_board *b, uint32_t now_ms)
{
    b->len = 0;
    b->overflow = 0;
    b->rx_errors = 0;
    b->setpoint_mm_s[0] = b->setpoint_mm_s[1] = 0;
    b->stop_flags = 0;
    b->last_rx_ms = now_ms;
    b->last_bumpers = 0;
}

static uint8_t motors_on(const rb_board *b)
{
    return b->setpoint_mm_s[0] != 0 || b->setpoint_mm_s[1] != 0;
}

uint8_t rb_flags(const rb_board *b)
{
    return (uint8_t)(b->stop_flags | (motors_on(b) ? RB_FLAG_MOTORS_ON : 0));
}

static void cut(rb_board *b, uint8_t why)
{
    /* A flag says that something was stopped: it is set only when a
     * setpoint was being tracked. */
    if (motors_on(b))
        b->stop_flags |= why;
    b->setpoint_mm_s[0] = b->setpoint_mm_s[1] = 0;
}

void rb_tick(rb_board *b, uint32_t now_ms, const rb_hw *hw)
{
    /* Unsigned difference: right across the 49-day wrap of the clock. */
    if ((uint32_t)(now_ms - b->last_rx_ms) >= RB_WATCHDOG_MS)
        cut(b, RB_FLAG_WATCHDOG_STOP);
    /* Only a bumper that has just been pressed cuts: one still held lets a
     * SET_SPEEDS that follows back the robot off. */
    if (hw->bumpers & (uint8_t)~b->last_bumpers)
        cut(b, RB_FLAG_BUMPER_STOP);
    b->last_bumpers = hw->bumpers;
}

static void put16(uint8_t *p, uint16_t v)
{
    p[0] = (uint8_t)v;
    p[1] = (uint8_t)(v >> 8);
}

static void put32(uint8_t *p, uint32_t v)
{
    put16(p, (uint16_t)v);
    put16(p + 2, (uint16_t)(v >> 16));
}

/* Header, body, CRC, then COBS into out. */
static size_t reply(uint8_t type, uint8_t seq, const uint8_t *body, uint8_t n, uint8_t *out)
{
    uint8_t raw[RB_MAX_FRAME];
    raw[0] = RB_PROTOCOL_VERSION;
    raw[1] = type;
    raw[2] = seq;
    for (uint8_t i = 0; i < n; i++)
        raw[3 + i] = body[i];
    put16(raw + 3 + n, rb_crc16(raw, 3u + n));
    return rb_cobs_encode(raw, 5u + n, out);
}

static size_t error_reply(uint8_t seq, uint8_t code, uint8_t detail, uint8_t *out)
{
    uint8_t body[2] = {code, detail};
    return reply(RB_ERROR, seq, body, 2, out);
}

static size_t handle(rb_board *b, const uint8_t *raw, uint8_t n, uint32_t now_ms,
                     const rb_hw *hw, uint8_t *out)
{
    uint8_t version = raw[0], type = raw[1], seq = raw[2];
    uint8_t body_len = (uint8_t)(n - 5);
    const uint8_t *body = raw + 3;
    if (version != RB_PROTOCOL_VERSION)
        return error_reply(seq, RB_ERR_BAD_VERSION, RB_PROTOCOL_VERSION, out);
    uint8_t want;
    switch (type) {
    case RB_SET_SPEEDS: want = 4; break;
    case RB_HELLO: case RB_STOP: case RB_HEARTBEAT: want = 0; break;
    default: return error_reply(seq, RB_ERR_UNKNOWN_TYPE, type, out);
    }
    if (body_len != want) {
        /* Answered, so the host hears why, and counted as the spec's
         * "body length does not fit its type" drop. */
        b->rx_errors++;
        return error_reply(seq, RB_ERR_BAD_LENGTH, type, out);
    }
    /* Only a request the board understood feeds the watchdog. */
    b->last_rx_ms = now_ms;
    if (type == RB_HELLO) {
        uint8_t v[7] = {RB_PROTOCOL_VERSION, RB_FIRMWARE_MAJOR, RB_FIRMWARE_MINOR};
        put16(v + 3, RB_PID_RATE_HZ);
        put16(v + 5, RB_TICKS_PER_WHEEL_REV);
        return reply(RB_VERSION, seq, v, sizeof v, out);
    }
    if (type == RB_SET_SPEEDS) {
        b->setpoint_mm_s[0] = (int16_t)(body[0] | (uint16_t)body[1] << 8);
        b->setpoint_mm_s[1] = (int16_t)(body[2] | (uint16_t)body[3] << 8);
        b->stop_flags = 0;
    } else if (type == RB_STOP) {
        b->setpoint_mm_s[0] = b->setpoint_mm_s[1] = 0;
    }
    uint8_t s[16];
    put32(s, now_ms);
    put32(s + 4, hw->left_ticks);
    put32(s + 8, hw->right_ticks);
    s[12] = hw->bumpers;
    s[13] = rb_flags(b);
    put16(s + 14, b->rx_errors);
    return reply(RB_STATE, seq, s, sizeof s, out);
}

static size_t frame_end(rb_board *b, uint32_t now_ms, const rb_hw *hw, uint8_t *out)
{
    uint8_t raw[RB_MAX_FRAME];
    int n = rb_cobs_decode(b->buf, b->len, raw, sizeof raw);
    if (n < RB_MIN_FRAME) { /* broken COBS, too long or too short */
        b->rx_errors++;
        return 0;
    }
    uint16_t crc = (uint16_t)(raw[n - 2] | (uint16_t)raw[n - 1] << 8);
    if (crc != rb_crc16(raw, (size_t)n - 2)) {
        b->rx_errors++;
        return 0;
    }
    return handle(b, raw, (uint8_t)n, now_ms, hw, out);
}

size_t rb_rx_byte(rb_board *b, uint8_t byte, uint32_t now_ms, const rb_hw *hw, uint8_t *out)
{
    size_t n = 0;
    if (byte == 0) {
        if (b->overflow)
            b->rx_errors++;
        else if (b->len > 0) /* empty frames (0x00 0x00) are padding */
            n = frame_end(b, now_ms, hw, out);
        b->len = 0;
        b->overflow = 0;
    } else if (!b->overflow) {
        if (b->len == sizeof b->buf) {
            b->overflow = 1;
            b->len = 0;
        } else {
            b->buf[b->len++] = byte;
        }
    }
    return n;
}
