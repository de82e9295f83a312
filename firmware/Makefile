# cablescaffold firmware: ATmega2560 (Arduino Mega 2560) build, flashing and the simavr harness.
#
#   make -C firmware                      build/cablescaffold.elf + .hex, prints flash and RAM use
#   make -C firmware flash PORT=/dev/ttyACM0   flash through the Arduino bootloader (avrdude)
#   make -C firmware sim                  build/cs_sim, the simavr harness (firmware/sim/)
#   make -C firmware fil                  build/cs_fil, firmware in the loop (sim/cs_fil.c)
#   make -C firmware stub                 build/stub/: the AVR layer on the stub core
#   make -C firmware stall STALL_MS=300   build/stall/: test build whose main loop stops
#   make -C firmware TICK_HZ=1000 BUILD=build/1k   any variant in its own directory
#   make -C firmware clean
#
# Debian packages: gcc-avr avr-libc binutils-avr (build), avrdude (flash), simavr libsimavr-dev
# libelf-dev (harness; the simavr MCU section in the ELF needs libsimavr-dev's header).

MCU      := atmega2560
F_CPU    := 16000000UL
TICK_HZ  ?= 200
BAUD     ?= 1000000
BUILD    ?= build
PORT     ?= /dev/ttyACM0
STALL_MS ?= 300
# What this layer drives and carries: 8-bit PWM (levels 0..255); telemetry frames per second
# (rate_hz / decimation) at most, 0: any (firmware/README.md, "UART budget"); the highest
# control rate, 0: any (the highest that carries a MOVE with the four encoders at the rig's top
# speed: firmware/README.md, "Control rate"; benchmarks/bench_firmware.py measures faster
# rates on a build with RATE_MAX_HZ=2000)
PWM_LEVELS_MAX := 255
TLM_MAX_HZ ?= 250
RATE_MAX_HZ ?= 400
# CORE=real builds firmware/core/*.c; CORE=stub builds avr/stub_core.c. Default: real once the
# core exists (core/cs_core.c and core/cs_core_impl.h), the stub until then.
CORE     ?= $(if $(and $(wildcard core/cs_core.c),$(wildcard core/cs_core_impl.h)),real,stub)
EXTRA    ?=

CC      := avr-gcc
OBJCOPY := avr-objcopy
SIZE    := avr-size
AVRDUDE := avrdude

SIMAVR_INC := /usr/include/simavr
MMCU_FLAGS := $(if $(wildcard $(SIMAVR_INC)/avr/avr_mcu_section.h),-DCS_WITH_MMCU -I$(SIMAVR_INC)/avr,)

HAL_SRCS := avr/main.c avr/hal_pwm.c avr/hal_encoder.c avr/hal_adc.c avr/hal_uart.c
ifeq ($(CORE),real)
CORE_SRCS := $(wildcard core/*.c)
CORE_INC  := -Icore
else
CORE_SRCS := avr/stub_core.c
CORE_INC  := -Iavr/stub -Icore -DCS_CORE_STUB
endif
SRCS := $(HAL_SRCS) $(CORE_SRCS)
HDRS := $(wildcard avr/*.h avr/stub/*.h core/*.h)

# Build id: CRC-32 (cksum) of the sources, headers and options, so equal builds get equal ids.
BUILD_ID := $(shell cat $(SRCS) $(HDRS) | { cat; echo "$(CORE) $(TICK_HZ) $(BAUD) $(TLM_MAX_HZ) $(RATE_MAX_HZ) $(EXTRA)"; } | cksum | cut -d' ' -f1)

CFLAGS := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DCS_TICK_HZ=$(TICK_HZ) -DCS_BAUD=$(BAUD)UL \
          -DCS_BUILD_ID=$(BUILD_ID)UL -DCS_PWM_LEVELS_MAX=$(PWM_LEVELS_MAX) \
          -DCS_TLM_MAX_HZ=$(TLM_MAX_HZ) -DCS_RATE_MAX_HZ=$(RATE_MAX_HZ) -Os -std=c99 -Wall -Wextra -Werror \
          -ffunction-sections -fdata-sections -Iavr $(CORE_INC) $(MMCU_FLAGS) $(EXTRA)
LDFLAGS := -mmcu=$(MCU) -Wl,--gc-sections
ifneq ($(MMCU_FLAGS),)
LDFLAGS += -Wl,--undefined=_mmcu,--section-start=.mmcu=0x910000
endif

OBJS := $(patsubst %.c,$(BUILD)/obj/%.o,$(SRCS))
# Objects depend on the options too: a changed CORE, TICK_HZ, BAUD or EXTRA rebuilds them.
FLAGS_FILE := $(BUILD)/cflags.txt
$(shell mkdir -p $(BUILD); echo '$(CFLAGS)' | cmp -s - $(FLAGS_FILE) 2>/dev/null || echo '$(CFLAGS)' > $(FLAGS_FILE))
ELF  := $(BUILD)/cablescaffold.elf
HEX  := $(BUILD)/cablescaffold.hex

.PHONY: all size flash sim fil stub stall clean check-avr
all: $(HEX) size

check-avr:
	@command -v $(CC) >/dev/null 2>&1 || { echo "avr-gcc not found: apt-get install gcc-avr avr-libc binutils-avr" >&2; exit 1; }

$(BUILD)/obj/%.o: %.c $(HDRS) Makefile $(FLAGS_FILE) | check-avr
	@mkdir -p $(dir $@)
	$(CC) $(CFLAGS) -c $< -o $@

$(ELF): $(OBJS)
	$(CC) $(LDFLAGS) $(OBJS) -o $@
	@echo "$(BUILD_ID)" > $(BUILD)/build_id.txt
	@echo "core=$(CORE) tick_hz=$(TICK_HZ) baud=$(BAUD) extra=$(EXTRA)" > $(BUILD)/config.txt

$(HEX): $(ELF)
	$(OBJCOPY) -O ihex -R .mmcu -R .eeprom -R .fuse -R .lock $< $@

# Flash = .text + .data (initial values), RAM = .data + .bss + .noinit, of 256 KB and 8 KB.
size: $(ELF)
	@$(SIZE) -A $(ELF) | awk -v core=$(CORE) -v id=$(BUILD_ID) -v hz=$(TICK_HZ) -v baud=$(BAUD) \
	  '$$1==".text"{t=$$2} $$1==".data"{d=$$2} $$1==".bss"{b=$$2} $$1==".noinit"{n=$$2} \
	  END{printf "%s: core=%s tick=%d Hz baud=%d build_id=%08x\n", "$(ELF)", core, hz, baud, id; \
	      printf "flash: %d bytes of 262144 (%.1f %%)\n", t+d, 100*(t+d)/262144; \
	      printf "RAM:   %d bytes of 8192 (%.1f %%) static (.data %d, .bss %d, .noinit %d); the rest is stack\n", d+b+n, 100*(d+b+n)/8192, d, b, n}'

flash: $(HEX)
	$(AVRDUDE) -c wiring -p m2560 -P $(PORT) -b 115200 -D -U flash:w:$(HEX):i

# ---- variants, each in its own build directory ----
stub:
	$(MAKE) BUILD=build/stub CORE=stub all
stall:
	$(MAKE) BUILD=build/stall EXTRA=-DCS_TEST_STALL_AFTER_MS=$(STALL_MS) all

# ---- the simavr harness (host) ----
HOSTCC ?= cc
SIM := build/cs_sim
sim: $(SIM)
$(SIM): sim/cs_sim.c sim/simavr_fixes.h sim/mega2560_map.h Makefile
	@mkdir -p build
	@test -f $(SIMAVR_INC)/sim_avr.h || { echo "simavr headers not found: apt-get install simavr libsimavr-dev libelf-dev" >&2; exit 1; }
	$(HOSTCC) -O2 -std=gnu99 -Wall -Wextra -Werror -I$(SIMAVR_INC) sim/cs_sim.c -o $@ -lsimavr -lelf
FIL := build/cs_fil
fil: $(FIL)
$(FIL): sim/cs_fil.c sim/simavr_fixes.h sim/mega2560_map.h Makefile
	@mkdir -p build
	@test -f $(SIMAVR_INC)/sim_avr.h || { echo "simavr headers not found: apt-get install simavr libsimavr-dev libelf-dev" >&2; exit 1; }
	$(HOSTCC) -O2 -std=gnu99 -Wall -Wextra -Werror -I$(SIMAVR_INC) sim/cs_fil.c -o $@ -lsimavr -lelf -lm

clean:
	rm -rf build
