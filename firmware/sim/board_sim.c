/* The real firmware image on simavr, wired up as the seed robot: UART0 on
 * a pty (simavr's uart_pty part), and a crude motor per wheel: its speed
 * follows the signed duty (PWM and direction pin) with a first-order lag,
 * and it makes encoder edges on D2/D3 in proportion to |speed|, so the
 * PIDs close their loops. The lag matters: a motor that reached its speed
 * at once would reverse the moment the PID asked it to slow down, and the
 * direction-blind encoder would read that as too fast, for good. The bumpers (D4..D6) are held released (high).
 *
 *   board_sim build/rover-board.elf
 *
 * stdout, a line each: "pty PATH" once the UART is on the pty, then
 * "motors on|off MS" whenever both PWM compare registers become zero or
 * one becomes non-zero, MS being the simulated milliseconds since reset.
 * The simulation is held to wall-clock speed (never ahead of it), so a
 * host's timing means what it would on the robot. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

#include "avr_ioport.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_time.h"
#include "uart_pty.h"

#define F_CPU 16000000ULL
/* Edges a second at full duty: 833 mm/s (3 km/h, the seed's top speed)
 * over 0.297 mm an edge. */
#define EDGES_PER_S_AT_FULL 2809.0
#define MOTOR_STEP_US 100
/* The wheel's time constant, seconds: a guess at the seed's geared motors. */
#define MOTOR_TAU_S 0.1

/* ATmega328P data-space addresses. */
#define PORTB 0x25
#define PORTD 0x2B

#define OCR1AL 0x88
#define OCR1BL 0x8A

static avr_t *avr;
static avr_irq_t *encoder_pin[2];
static double edge_debt[2];
static double speed[2]; /* -1..1 of full speed */
static uint8_t encoder_level[2];
static int motors_were_on = -1;

static double sim_ms(void) { return (double)avr->cycle * 1000.0 / (double)F_CPU; }

static avr_cycle_count_t motor_step(avr_t *a, avr_cycle_count_t when, void *param)
{
    (void)param;
    uint8_t pwm[2] = {a->data[OCR1AL], a->data[OCR1BL]};
    for (int i = 0; i < 2; i++) {
        int forward = i == 0 ? (a->data[PORTD] >> 7) & 1 : a->data[PORTB] & 1;
        double duty = (forward ? 1.0 : -1.0) * pwm[i] / 255.0;
        speed[i] += (duty - speed[i]) * (MOTOR_STEP_US * 1e-6) / MOTOR_TAU_S;
        /* Single-channel encoders count edges whatever the direction. */
        edge_debt[i] += fabs(speed[i]) * EDGES_PER_S_AT_FULL * MOTOR_STEP_US * 1e-6;
        if (edge_debt[i] >= 1.0) {
            edge_debt[i] -= 1.0;
            encoder_level[i] ^= 1;
            avr_raise_irq(encoder_pin[i], encoder_level[i]);
        }
    }
    int on = pwm[0] != 0 || pwm[1] != 0;
    if (on != motors_were_on) {
        printf("motors %s %.3f\n", on ? "on" : "off", sim_ms());
        fflush(stdout);
        motors_were_on = on;
    }
    return when + avr_usec_to_cycles(a, MOTOR_STEP_US);
}

static double wall_s(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + (double)t.tv_nsec * 1e-9;
}

int main(int argc, char **argv)
{
    if (argc != 2) {
        fprintf(stderr, "usage: %s rover-board.elf\n", argv[0]);
        return 2;
    }
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(argv[1], &fw) != 0) {
        fprintf(stderr, "board_sim: cannot read %s\n", argv[1]);
        return 2;
    }
    avr = avr_make_mcu_by_name("atmega328p");
    if (!avr) {
        fprintf(stderr, "board_sim: simavr has no atmega328p\n");
        return 2;
    }
    avr_init(avr);
    avr_load_firmware(avr, &fw);
    avr->frequency = F_CPU;
    avr->log = LOG_ERROR;

    static uart_pty_t pty;
    uart_pty_init(avr, &pty);
    uart_pty_connect(&pty, '0');

    encoder_pin[0] = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 2);
    encoder_pin[1] = avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), 3);
    for (int pin = 4; pin <= 6; pin++) /* bumpers released */
        avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('D'), pin), 1);
    avr_cycle_timer_register_usec(avr, MOTOR_STEP_US, motor_step, NULL);

    printf("pty %s\n", pty.pty.slavename);
    fflush(stdout);

    double start = wall_s();
    for (unsigned long n = 0;; n++) {
        int state = avr_run(avr);
        if (state == cpu_Done || state == cpu_Crashed) {
            fprintf(stderr, "board_sim: the AVR stopped (state %d) at %.3f ms\n", state, sim_ms());
            return 1;
        }
        if ((n & 0x3FF) == 0) {
            double ahead = sim_ms() * 1e-3 - (wall_s() - start);
            if (ahead > 0.001)
                usleep((useconds_t)(ahead * 1e6));
        }
    }
}
