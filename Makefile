# meshlod: the two commands a new machine needs are `make demo` and `make test`.
# Every target first runs scripts/install-deps.sh (quick when everything is installed).

BUILD       ?= build
BUILD_ASAN  ?= build-asan
BUILD_FUZZ  ?= build-fuzz
FUZZ_SECONDS ?= 60
JOBS        ?= 2
DEMO_INPUT  ?= data/lee_perry_smith/LeePerrySmith.obj
OUT         ?= out

.PHONY: deps build demo test test-sanitize fuzz bench clean

deps:
	@bash scripts/install-deps.sh

$(BUILD)/build.ninja: CMakeLists.txt | deps
	cmake -S . -B $(BUILD) -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo

build: deps $(BUILD)/build.ninja
	cmake --build $(BUILD) -j $(JOBS)

demo: build
	@bash scripts/demo.sh $(BUILD)/bin $(DEMO_INPUT) $(OUT)

test: build
	ctest --test-dir $(BUILD) --output-on-failure -j $(JOBS)

test-sanitize: deps
	cmake -S . -B $(BUILD_ASAN) -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMESHLOD_SANITIZE=ON -DMESHLOD_BUILD_BENCHMARKS=OFF
	cmake --build $(BUILD_ASAN) -j $(JOBS)
	ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 ctest --test-dir $(BUILD_ASAN) --output-on-failure -j $(JOBS)

# libFuzzer (clang, ASan + UBSan): each target for FUZZ_SECONDS on its saved corpus in
# fuzz/corpus/<target>/, which keeps what it finds; `make test` replays that corpus.
fuzz:
	@bash scripts/install-deps.sh --fuzz
	CC=clang CXX=clang++ cmake -S . -B $(BUILD_FUZZ) -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMESHLOD_FUZZ=ON \
	  -DMESHLOD_BUILD_TESTS=OFF -DMESHLOD_BUILD_BENCHMARKS=OFF -DMESHLOD_BUILD_VIEWER=OFF
	cmake --build $(BUILD_FUZZ) -j $(JOBS) --target fuzz_load fuzz_simplify fuzz_bake
	for target in load simplify bake; do \
	  $(BUILD_FUZZ)/bin/fuzz_$$target fuzz/corpus/$$target -max_total_time=$(FUZZ_SECONDS) -max_len=16384 \
	    -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 || exit 1; \
	done

bench: build
	@bash scripts/install-deps.sh --bench
	@bash scripts/bench.sh $(BUILD)/bin

clean:
	rm -rf $(BUILD) $(BUILD_ASAN) $(BUILD_FUZZ) $(OUT)
