/* The wheel speed PIDs, as rover models them (src/control/pid.rs and
 * src/sim/arduino.rs): the same recurrence, so the simulator's robot and
 * the real one steer alike. Portable C99; float because the AVR has no
 * double (avr-gcc's double is 32-bit) and soft float is cheap at 50 Hz. */
#ifndef ROVER_BOARD_PID_H
#define ROVER_BOARD_PID_H

#include <stdint.h>

/* Metres a wheel rim travels per encoder edge: pi * 0.145 m / 1536. */
#define RB_TICK_M (3.14159265358979 * 0.145 / 1536.0)
/* The PIDs work in km/h, the unit the thesis gives wheel speeds in. */
#define RB_PID_UNIT_PER_MPS 3.6f
#define RB_PID_PERIOD_S (1.0f / 50.0f)

typedef struct {
    float kp, ki, kd;
    float integral;
    float last_measurement;
    uint8_t has_last;
} rb_pid;

void rb_pid_init(rb_pid *p, float kp, float ki, float kd);
void rb_pid_reset(rb_pid *p);
/* One period of dt_s: the duty in -1..1 (parallel form, conditional
 * integration against wind-up, derivative on the measurement). */
float rb_pid_update(rb_pid *p, float setpoint, float measurement, float dt_s);

typedef struct {
    rb_pid pid;
    float sign; /* the last non-zero setpoint's: the encoder is direction-blind */
    uint32_t last_ticks;
} rb_wheel;

/* side 0: the left wheel's gains, 1: the right's. */
void rb_wheel_init(rb_wheel *w, uint8_t side);
/* One PID period: encoder now at `ticks`, `elapsed_s` since the last call.
 * A zero setpoint cuts the motor (duty 0) and resets the PID. */
float rb_wheel_step(rb_wheel *w, int16_t setpoint_mm_s, uint32_t ticks, float elapsed_s);

#endif
