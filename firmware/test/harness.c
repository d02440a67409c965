/* The host test harness: protocol.c and pid.c, driven by a script on
 * stdin, one command a line, one answer line each (so a caller can pair
 * them up, or talk to it line by line):
 *
 *   rx T HEX            at board time T ms: the safety checks (rb_tick),
 *                       then the bytes, in order  -> "tx HEX" (the replies'
 *                       bytes, delimiters included; "tx" alone when none)
 *   tick T              the safety checks at time T  -> "ok"
 *   hw L R B            encoder ticks left, right and the bumper bits
 *                       (decimal)  -> "ok"
 *   state               -> "state SP_L SP_R FLAGS RX_ERRORS"
 *   wheel S SP TICKS E  one PID period of wheel S (0 left, 1 right):
 *                       setpoint SP mm/s, encoder at TICKS, E s elapsed
 *                       -> "duty D" (%.9g)
 *
 * Anything else answers "err ..." so a broken script shows at once. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../src/pid.h"
#include "../src/protocol.h"

static int hexval(char c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

int main(void)
{
    rb_board board;
    rb_hw hw = {0, 0, 0};
    rb_wheel wheels[2];
    char line[8192];
    rb_init(&board, 0);
    rb_wheel_init(&wheels[0], 0);
    rb_wheel_init(&wheels[1], 1);
    while (fgets(line, sizeof line, stdin)) {
        char cmd[16] = "";
        unsigned long t = 0;
        int used = 0;
        if (sscanf(line, "%15s%n", cmd, &used) != 1)
            continue; /* blank lines answer nothing */
        const char *rest = line + used;
        if (strcmp(cmd, "rx") == 0) {
            char hex[8192] = "";
            if (sscanf(rest, "%lu %8191s", &t, hex) < 1) {
                printf("err rx wants T HEX\n");
                continue;
            }
            rb_tick(&board, (uint32_t)t, &hw);
            fputs("tx", stdout);
            int first = 1;
            for (size_t i = 0; hex[i] && hex[i + 1]; i += 2) {
                int hi = hexval(hex[i]), lo = hexval(hex[i + 1]);
                if (hi < 0 || lo < 0)
                    break;
                uint8_t out[RB_MAX_ENCODED];
                size_t n = rb_rx_byte(&board, (uint8_t)(hi << 4 | lo), (uint32_t)t, &hw, out);
                for (size_t k = 0; k < n; k++) {
                    printf("%s%02x", first ? " " : "", out[k]);
                    first = 0;
                }
            }
            putchar('\n');
        } else if (strcmp(cmd, "tick") == 0 && sscanf(rest, "%lu", &t) == 1) {
            rb_tick(&board, (uint32_t)t, &hw);
            printf("ok\n");
        } else if (strcmp(cmd, "hw") == 0) {
            unsigned long l, r, bits;
            if (sscanf(rest, "%lu %lu %lu", &l, &r, &bits) != 3) {
                printf("err hw wants L R B\n");
                continue;
            }
            hw.left_ticks = (uint32_t)l;
            hw.right_ticks = (uint32_t)r;
            hw.bumpers = (uint8_t)bits;
            printf("ok\n");
        } else if (strcmp(cmd, "state") == 0) {
            printf("state %d %d %u %u\n", board.setpoint_mm_s[0], board.setpoint_mm_s[1],
                   rb_flags(&board), board.rx_errors);
        } else if (strcmp(cmd, "wheel") == 0) {
            unsigned side;
            int sp;
            unsigned long ticks;
            double elapsed;
            if (sscanf(rest, "%u %d %lu %lf", &side, &sp, &ticks, &elapsed) != 4 || side > 1) {
                printf("err wheel wants S SP TICKS E\n");
                continue;
            }
            float d = rb_wheel_step(&wheels[side], (int16_t)sp, (uint32_t)ticks, (float)elapsed);
            printf("duty %.9g\n", d);
        } else {
            printf("err unknown command %s\n", cmd);
        }
        fflush(stdout);
    }
    return 0;
}
