#include "pid.h"

void rb_pid_init(rb_pid *p, float kp, float ki, float kd)
{
    p->kp = kp;
    p->ki = ki;
    p->kd = kd;
    rb_pid_reset(p);
}

void rb_pid_reset(rb_pid *p)
{
    p->integral = 0.0f;
    p->last_measurement = 0.0f;
    p->has_last = 0;
}

float rb_pid_update(rb_pid *p, float setpoint, float measurement, float dt_s)
{
    float e = setpoint - measurement;
    float derivative = 0.0f;
    if (p->has_last && dt_s > 0.0f)
        derivative = -(measurement - p->last_measurement) / dt_s;
    p->last_measurement = measurement;
    p->has_last = 1;
    float unclamped = p->kp * e + p->ki * (p->integral + e * dt_s) + p->kd * derivative;
    /* Integrate only while that would not push a saturated output further. */
    if (!((unclamped > 1.0f && e > 0.0f) || (unclamped < -1.0f && e < 0.0f)))
        p->integral += e * dt_s;
    float u = p->kp * e + p->ki * p->integral + p->kd * derivative;
    return u > 1.0f ? 1.0f : (u < -1.0f ? -1.0f : u);
}

void rb_wheel_init(rb_wheel *w, uint8_t side)
{
    /* The seed's gains (robots/nexus-2wd.yaml). */
    if (side == 0)
        rb_pid_init(&w->pid, 0.5f, 1.5f, 0.01f);
    else
        rb_pid_init(&w->pid, 0.55f, 1.695f, 0.011f);
    w->sign = 1.0f;
    w->last_ticks = 0;
}

float rb_wheel_step(rb_wheel *w, int16_t setpoint_mm_s, uint32_t ticks, float elapsed_s)
{
    uint32_t counted = ticks - w->last_ticks; /* wraps with the counter */
    w->last_ticks = ticks;
    if (setpoint_mm_s == 0) {
        /* Holding zero with a direction-blind encoder would read a wheel
         * rolling back as rolling forward and drive it away: cut instead. */
        rb_pid_reset(&w->pid);
        return 0.0f;
    }
    w->sign = setpoint_mm_s > 0 ? 1.0f : -1.0f;
    float measured_mps = w->sign * (float)counted * (float)RB_TICK_M / elapsed_s;
    return rb_pid_update(&w->pid, (float)setpoint_mm_s * 0.001f * RB_PID_UNIT_PER_MPS,
                         measured_mps * RB_PID_UNIT_PER_MPS, RB_PID_PERIOD_S);
}
