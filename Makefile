# meshlod: the two commands a new machine needs are `make demo` and `make test`.
# Every target first runs scripts/install-deps.sh (quick when everything is installed).

BUILD       ?= build
BUILD_ASAN  ?= build-asan
JOBS        ?= 2
DEMO_INPUT  ?= data/lee_perry_smith/LeePerrySmith.obj
OUT         ?= out

.PHONY: deps build demo test test-sanitize bench clean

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

bench: build
	@bash scripts/install-deps.sh --bench
	@bash scripts/bench.sh $(BUILD)/bin

clean:
	rm -rf $(BUILD) $(BUILD_ASAN) $(OUT)
