# The motor board's firmware (docs/board-protocol.md).
#   make                  build/rover-board.elf and .hex, and their size
#   make host             build/host/harness: protocol.c + pid.c for the host
#   make flash PORT=...   write the .hex to an Uno with avrdude
MCU = atmega328p
F_CPU = 16000000UL
PORT ?= /dev/ttyACM0

AVR_CC = avr-gcc
AVR_OBJCOPY = avr-objcopy
AVR_SIZE = avr-size
AVR_CFLAGS = -mmcu=$(MCU) -DF_CPU=$(F_CPU) -Os -std=gnu99 -Wall -Wextra -Werror \
	-ffunction-sections -fdata-sections
AVR_LDFLAGS = -mmcu=$(MCU) -Wl,--gc-sections

HOST_CC ?= cc
HOST_CFLAGS = -std=c99 -O2 -Wall -Wextra -Werror -pedantic

PORTABLE = src/protocol.c src/pid.c
HEADERS = src/protocol.h src/pid.h

.PHONY: all host flash clean sim

all: build/rover-board.hex
	$(AVR_SIZE) build/rover-board.elf

build/rover-board.elf: src/main.c $(PORTABLE) $(HEADERS)
	@mkdir -p build
	$(AVR_CC) $(AVR_CFLAGS) $(AVR_LDFLAGS) -o $@ src/main.c $(PORTABLE) -lm

build/rover-board.hex: build/rover-board.elf
	$(AVR_OBJCOPY) -O ihex -R .eeprom $< $@

host: build/host/harness

build/host/harness: test/harness.c $(PORTABLE) $(HEADERS)
	@mkdir -p build/host
	$(HOST_CC) $(HOST_CFLAGS) -o $@ test/harness.c $(PORTABLE) -lm

flash: build/rover-board.hex
	avrdude -p $(MCU) -c arduino -P $(PORT) -b 115200 -U flash:w:$<:i

clean:
	rm -rf build

# The image on simavr with its UART on a pty (needs libsimavr-dev).
sim: build/board_sim

build/board_sim: sim/board_sim.c
	@mkdir -p build
	$(HOST_CC) -std=gnu99 -O2 -Wall -Wextra -Werror -I/usr/include/simavr -I/usr/include/simavr/parts \
		-o $@ sim/board_sim.c -lsimavrparts -lsimavr -lelf -lpthread -lutil -lm
