/* The rover board protocol, version 1 (docs/board-protocol.md): framing,
 * CRC and the board's side of the requests. Portable C99: no AVR headers
 * and no globals, so the host test harness runs exactly this code. */
#ifndef ROVER_BOARD_PROTOCOL_H
#define ROVER_BOARD_PROTOCOL_H

#include <stddef.h>
#include <stdint.h>

#define RB_PROTOCOL_VERSION 1
#define RB_FIRMWARE_MAJOR 0
#define RB_FIRMWARE_MINOR 1
#define RB_PID_RATE_HZ 50
#define RB_TICKS_PER_WHEEL_REV 1536
#define RB_WATCHDOG_MS 200

/* A decoded frame, CRC included, is 5..32 bytes; COBS adds one byte per
 * 254 and the 0x00 delimiter, so an encoded reply needs at most 34. */
#define RB_MAX_FRAME 32
#define RB_MIN_FRAME 5
#define RB_MAX_ENCODED (RB_MAX_FRAME + 2)

#define RB_HELLO 0x01
#define RB_SET_SPEEDS 0x02
#define RB_STOP 0x03
#define RB_HEARTBEAT 0x04
#define RB_VERSION 0x81
#define RB_STATE 0x82
#define RB_ERROR 0x8F

#define RB_FLAG_MOTORS_ON 0x01
#define RB_FLAG_WATCHDOG_STOP 0x02
#define RB_FLAG_BUMPER_STOP 0x04

#define RB_ERR_BAD_VERSION 1
#define RB_ERR_UNKNOWN_TYPE 2
#define RB_ERR_BAD_LENGTH 3

/* What the hardware reads, handed in by main.c (or the harness). */
typedef struct {
    uint32_t left_ticks;
    uint32_t right_ticks;
    uint8_t bumpers; /* bit i: bumper i pressed */
} rb_hw;

typedef struct {
    /* Receiver: the COBS bytes of the frame being read. */
    uint8_t buf[RB_MAX_ENCODED];
    uint8_t len;
    uint8_t overflow; /* an over-long run: drop up to the next 0x00 */
    uint16_t rx_errors;
    /* What the wheels should do: main.c cuts a wheel whose setpoint is 0. */
    int16_t setpoint_mm_s[2];
    uint8_t stop_flags; /* WATCHDOG_STOP | BUMPER_STOP */
    uint32_t last_rx_ms;
    uint8_t last_bumpers;
} rb_board;

uint16_t rb_crc16(const uint8_t *data, size_t len);
/* Encodes len bytes and the 0x00 delimiter into out (room for len + 2 when
 * len < 254); returns the bytes written. */
size_t rb_cobs_encode(const uint8_t *data, size_t len, uint8_t *out);
/* Decodes a COBS frame without its delimiter; returns the decoded length,
 * or -1 when the encoding is broken or out (of cap bytes) would overflow. */
int rb_cobs_decode(const uint8_t *data, size_t len, uint8_t *out, size_t cap);

void rb_init(rb_board *b, uint32_t now_ms);
/* The safety checks, called often (every main-loop pass): the watchdog and
 * the bumpers. */
void rb_tick(rb_board *b, uint32_t now_ms, const rb_hw *hw);
/* Feeds one received byte. When it completes a frame that earns a reply,
 * the encoded reply (delimiter included, at most RB_MAX_ENCODED bytes) is
 * written to out and its length returned; otherwise 0. */
size_t rb_rx_byte(rb_board *b, uint8_t byte, uint32_t now_ms, const rb_hw *hw, uint8_t *out);
uint8_t rb_flags(const rb_board *b);

#endif
