# The firmware's portable core, built and tested on the host (POSIX): `make -C <this folder>`,
# or `make firmware` at the top of the repository. Output under $(BUILD).
#
#   make test    the core's unit tests (cmocka; test/test_*.c), under ASan and UBSan
#   make lib     libdea_device.so: the core for the host's Python (ctypes)
#   make check   cppcheck over the core
#   make all     all three
BUILD ?= ../../../build/firmware
CC ?= cc
CSTD = -std=c11 -pedantic
WARN = -Wall -Wextra -Werror -Wshadow -Wconversion -Wstrict-prototypes
CFLAGS_CORE = $(CSTD) $(WARN) -Iinclude
SANITIZE = -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
CORE = $(wildcard core/*.c)
HEADERS = $(wildcard include/dea/*.h)

.PHONY: all test lib check clean
all: test lib check

$(BUILD):
	mkdir -p $@

TESTS = $(patsubst test/%.c,$(BUILD)/%,$(wildcard test/test_*.c))

$(BUILD)/test_%: $(CORE) $(HEADERS) test/test_%.c | $(BUILD)
	$(CC) $(CFLAGS_CORE) -O1 -g $(SANITIZE) $(CORE) test/test_$*.c -lcmocka -o $@

test: $(TESTS)
	@for t in $(TESTS); do $$t || exit 1; done

$(BUILD)/libdea_device.so: $(CORE) $(HEADERS) host/ctypes_api.c | $(BUILD)
	$(CC) $(CFLAGS_CORE) -O2 -fPIC -shared $(CORE) host/ctypes_api.c -o $@

lib: $(BUILD)/libdea_device.so

check:
	cppcheck --quiet --error-exitcode=1 --std=c11 --enable=warning,style,performance,portability \
	  --inline-suppr -Iinclude core host

clean:
	rm -rf $(BUILD)
