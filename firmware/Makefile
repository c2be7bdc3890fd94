# The firmware of the SMA wire driver, for an ATmega328P at 16 MHz (Arduino Uno, Nano).
#
#   make                  build/sma_firmware.hex, and its flash and RAM use (avr-size)
#   make check            the host programs: protocol.c against test_vectors.txt, and the
#                         device's rules (device.c), compiled with the system gcc
#   make flash            write the .hex with avrdude through the board's bootloader
#                         (PORT=/dev/ttyACM0; an old-bootloader Nano: AVRDUDE_BAUD=57600)
#   make CHANNELS=2 ...   build options (config.h): CHANNELS, SAMPLE_RATE_HZ, BAUD, MEASURES,
#                         MAX_DUTY, TIMEOUT_PERIODS, HIGH_POWER_DUTY, HIGH_POWER_MS,
#                         OVERCURRENT_COUNTS, POSITION_MIN, POSITION_MAX
#   make BUILD=dir        put every output in dir (the tests build in a temporary folder)

MCU ?= atmega328p
F_CPU ?= 16000000UL
BUILD ?= build

CC_AVR ?= avr-gcc
OBJCOPY ?= avr-objcopy
SIZE ?= avr-size
HOST_CC ?= gcc
AVRDUDE ?= avrdude
PROGRAMMER ?= arduino
PORT ?= /dev/ttyACM0
AVRDUDE_BAUD ?= 115200

OPTIONS := CHANNELS SAMPLE_RATE_HZ BAUD MEASURES MAX_DUTY TIMEOUT_PERIODS HIGH_POWER_DUTY \
           HIGH_POWER_MS OVERCURRENT_COUNTS POSITION_MIN POSITION_MAX
DEFINES := $(foreach option,$(OPTIONS),$(if $($(option)),-D$(option)=$($(option))))

WARNINGS := -Wall -Wextra -Wshadow -Wstrict-prototypes
CFLAGS_AVR := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -Os -std=gnu99 $(WARNINGS) -ffunction-sections \
              -fdata-sections $(DEFINES) $(EXTRA_CFLAGS)
LDFLAGS_AVR := -mmcu=$(MCU) -Wl,--gc-sections
CFLAGS_HOST := -std=c99 -pedantic -O2 $(WARNINGS) -Werror

SOURCES := main.c device.c protocol.c
HEADERS := config.h device.h protocol.h
ELF := $(BUILD)/sma_firmware.elf
HEX := $(BUILD)/sma_firmware.hex

.PHONY: all size check flash clean FORCE

all: $(HEX) size

$(BUILD):
	mkdir -p $@

# The compiler's options, in a file that changes when they do: `make CHANNELS=2` rebuilds.
$(BUILD)/options: FORCE | $(BUILD)
	@echo '$(CC_AVR) $(CFLAGS_AVR) $(LDFLAGS_AVR)' | cmp -s - $@ || \
	  echo '$(CC_AVR) $(CFLAGS_AVR) $(LDFLAGS_AVR)' > $@

$(ELF): $(SOURCES) $(HEADERS) $(BUILD)/options | $(BUILD)
	$(CC_AVR) $(CFLAGS_AVR) $(LDFLAGS_AVR) -o $@ $(SOURCES)

$(HEX): $(ELF)
	$(OBJCOPY) -O ihex -R .eeprom $< $@

# Flash: .text + .data; RAM at start: .data + .bss (the stack takes the rest of the 2 KiB).
size: $(ELF)
	$(SIZE) --format=avr --mcu=$(MCU) $<

$(BUILD)/host_vectors: host_vectors.c protocol.c protocol.h | $(BUILD)
	$(HOST_CC) $(CFLAGS_HOST) -o $@ host_vectors.c protocol.c

$(BUILD)/host_safety: host_safety.c device.c device.h protocol.c protocol.h | $(BUILD)
	$(HOST_CC) $(CFLAGS_HOST) -o $@ host_safety.c device.c protocol.c

check: $(BUILD)/host_vectors $(BUILD)/host_safety
	$(BUILD)/host_vectors test_vectors.txt
	$(BUILD)/host_safety

flash: $(HEX)
	$(AVRDUDE) -p $(MCU) -c $(PROGRAMMER) -P $(PORT) -b $(AVRDUDE_BAUD) -D \
	  -U flash:w:$(HEX):i

clean:
	rm -rf $(BUILD)
