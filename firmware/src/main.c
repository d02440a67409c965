/* The motor board: an ATmega328P at 16 MHz (the seed's Arduino Uno).
 * Pins: D9 (OC1A) left PWM, D10 (OC1B) right PWM, D7 left and D8 right
 * direction (high: forward), D2 (INT0) left and D3 (INT1) right encoder,
 * D4..D6 bumpers 0..2 to ground (pull-ups). The protocol and the PIDs are
 * portable (protocol.c, pid.c); this file is only the hardware. */
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/wdt.h>
#include <util/atomic.h>

#include "pid.h"
#include "protocol.h"

#define BAUD 115200UL

/* Power-of-two rings: the index wraps with a mask. */
#define RX_RING 64
#define TX_RING 128

static volatile uint8_t rx_ring[RX_RING];
static volatile uint8_t rx_head, rx_tail;
static volatile uint8_t tx_ring[TX_RING];
static volatile uint8_t tx_head, tx_tail;
static volatile uint32_t clock_ms;
static volatile uint32_t ticks[2];

/* After a watchdog reset the watchdog stays on (at its shortest period):
 * turn it off before anything else, or the board resets forever. */
void early_wdt_off(void) __attribute__((naked, used, section(".init3")));
void early_wdt_off(void)
{
    MCUSR = 0;
    wdt_disable();
}

ISR(USART_RX_vect)
{
    uint8_t b = UDR0;
    uint8_t next = (uint8_t)((rx_head + 1) & (RX_RING - 1));
    if (next != rx_tail) { /* a full ring drops the byte; the CRC catches it */
        rx_ring[rx_head] = b;
        rx_head = next;
    }
}

ISR(USART_UDRE_vect)
{
    if (tx_tail == tx_head) {
        UCSR0B &= (uint8_t)~_BV(UDRIE0);
        return;
    }
    UDR0 = tx_ring[tx_tail];
    tx_tail = (uint8_t)((tx_tail + 1) & (TX_RING - 1));
}

ISR(TIMER2_COMPA_vect) { clock_ms++; }
ISR(INT0_vect) { ticks[0]++; }
ISR(INT1_vect) { ticks[1]++; }

static uint32_t now_ms(void)
{
    uint32_t t;
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { t = clock_ms; }
    return t;
}

static void send(const uint8_t *p, uint8_t n)
{
    for (uint8_t i = 0; i < n; i++) {
        uint8_t next = (uint8_t)((tx_head + 1) & (TX_RING - 1));
        while (next == tx_tail)
            ; /* the ring holds three replies: this only waits on a flood */
        tx_ring[tx_head] = p[i];
        tx_head = next;
        UCSR0B |= _BV(UDRIE0);
    }
}

/* duty in -1..1 onto a direction pin and an 8-bit compare register. */
static void drive(uint8_t side, float duty)
{
    uint8_t forward = duty >= 0.0f;
    float mag = forward ? duty : -duty;
    uint8_t pwm = (uint8_t)(mag * 255.0f + 0.5f);
    if (side == 0) {
        if (forward) PORTD |= _BV(PD7); else PORTD &= (uint8_t)~_BV(PD7);
        OCR1A = pwm;
    } else {
        if (forward) PORTB |= _BV(PB0); else PORTB &= (uint8_t)~_BV(PB0);
        OCR1B = pwm;
    }
}

static void setup(void)
{
    /* UART0 8N1, double speed: UBRR 16 gives 117 647 baud (2.1 % fast),
     * what the Arduino core uses too; without U2X the error is 3.5 %. */
    UCSR0A = _BV(U2X0);
    UBRR0 = (uint16_t)(F_CPU / (8 * BAUD) - 1);
    UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);
    UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);

    /* Timer1: phase-correct 8-bit PWM, no prescaler: 16 MHz / 510. */
    DDRB |= _BV(PB1) | _BV(PB2) | _BV(PB0);
    DDRD |= _BV(PD7);
    OCR1A = 0;
    OCR1B = 0;
    TCCR1A = _BV(COM1A1) | _BV(COM1B1) | _BV(WGM10);
    TCCR1B = _BV(CS10);

    /* Timer2: CTC, /128, 125 counts: a 1 kHz compare interrupt. */
    TCCR2A = _BV(WGM21);
    OCR2A = 124;
    TCCR2B = _BV(CS22) | _BV(CS20);
    TIMSK2 = _BV(OCIE2A);

    /* Encoders on INT0/INT1, every edge; pull-ups for open-collector ones. */
    DDRD &= (uint8_t)~(_BV(PD2) | _BV(PD3));
    PORTD |= _BV(PD2) | _BV(PD3);
    EICRA = _BV(ISC00) | _BV(ISC10);
    EIMSK = _BV(INT0) | _BV(INT1);

    /* Bumpers: inputs with pull-ups, low when pressed. */
    DDRD &= (uint8_t)~(_BV(PD4) | _BV(PD5) | _BV(PD6));
    PORTD |= _BV(PD4) | _BV(PD5) | _BV(PD6);
}

static void read_hw(rb_hw *hw)
{
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE)
    {
        hw->left_ticks = ticks[0];
        hw->right_ticks = ticks[1];
    }
    hw->bumpers = (uint8_t)((~PIND >> PD4) & 0x07);
}

int main(void)
{
    static rb_board board;
    static rb_wheel wheels[2];
    rb_hw hw;
    uint8_t out[RB_MAX_ENCODED];

    setup();
    rb_init(&board, 0);
    rb_wheel_init(&wheels[0], 0);
    rb_wheel_init(&wheels[1], 1);
    sei();
    /* The hardware watchdog resets a board whose main loop hangs; the
     * protocol's 200 ms watchdog (rb_tick) covers a silent host. */
    wdt_enable(WDTO_120MS);
    uint32_t last_loop = now_ms();
    for (;;) {
        wdt_reset();
        uint32_t now = now_ms();
        read_hw(&hw);
        rb_tick(&board, now, &hw);
        while (rx_tail != rx_head) {
            uint8_t b = rx_ring[rx_tail];
            rx_tail = (uint8_t)((rx_tail + 1) & (RX_RING - 1));
            uint8_t n = (uint8_t)rb_rx_byte(&board, b, now, &hw, out);
            if (n)
                send(out, n);
        }
        /* A zero setpoint (STOP, watchdog, bumper) cuts its motor now, not
         * at the next PID period. */
        for (uint8_t i = 0; i < 2; i++)
            if (board.setpoint_mm_s[i] == 0)
                drive(i, 0.0f);
        uint32_t elapsed = now - last_loop;
        if (elapsed >= 1000 / RB_PID_RATE_HZ) {
            last_loop = now;
            read_hw(&hw);
            for (uint8_t i = 0; i < 2; i++) {
                uint32_t t = i == 0 ? hw.left_ticks : hw.right_ticks;
                drive(i, rb_wheel_step(&wheels[i], board.setpoint_mm_s[i], t,
                                       (float)elapsed * 0.001f));
            }
        }
    }
}
