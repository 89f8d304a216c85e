# SPDX-License-Identifier: MIT
# earshot: `make demo` and `make test` are the two commands a newcomer needs (README.md).
# Both install what is missing (Debian packages, scripts/setup.sh), build, then run. Idempotent.
BUILD      ?= build
ASAN_BUILD ?= build-asan
FUZZ_BUILD ?= build-fuzz
FUZZ_SECONDS ?= 300
JOBS       ?= 2

.PHONY: all setup build demo test test-asan fuzz fuzz-smoke bench format clean

all: build

setup:
	@scripts/setup.sh full

$(BUILD)/CMakeCache.txt: | setup
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release

build: setup $(BUILD)/CMakeCache.txt
	cmake --build $(BUILD) -j$(JOBS)

demo: build
	$(BUILD)/earshot demo --output-dir $(BUILD)/demo

test: build
	cd $(BUILD) && ctest --output-on-failure -j$(JOBS) --timeout 600
	$(MAKE) fuzz-smoke

# The libFuzzer targets of fuzz/ (clang-14, ASan + UBSan; docs/fuzzing.md) in their own build: `make test` runs
# each for 60 s and fails on any finding; `make fuzz` runs each for FUZZ_SECONDS (300 s), keeping the corpus.
fuzz-smoke: setup
	JOBS=$(JOBS) scripts/fuzz.sh $(FUZZ_BUILD) 60

fuzz: setup
	JOBS=$(JOBS) scripts/fuzz.sh $(FUZZ_BUILD) $(FUZZ_SECONDS)

# The tests under AddressSanitizer and UndefinedBehaviorSanitizer (CI runs this after `make test`): unit,
# property, golden and rt. The integration label (real jackd, headless Chromium, wall-clock pacing) runs in
# `make test` only: under ASan its real-time runs fall behind and measure the sanitizer, not earshot.
$(ASAN_BUILD)/CMakeCache.txt: | setup
	cmake -S . -B $(ASAN_BUILD) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DEARSHOT_SANITIZE=ON -DEARSHOT_BENCH=OFF

test-asan: setup $(ASAN_BUILD)/CMakeCache.txt
	cmake --build $(ASAN_BUILD) -j$(JOBS)
	cd $(ASAN_BUILD) && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 \
	  ctest --output-on-failure -j$(JOBS) --timeout 1200 -LE integration

bench: build
	$(BUILD)/earshot_bench

format:
	clang-format -i $$(git ls-files '*.cpp' '*.hpp')

clean:
	rm -rf $(BUILD) $(ASAN_BUILD) $(FUZZ_BUILD)
