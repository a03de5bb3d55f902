# Two commands on a fresh Debian 12 machine:
#   make demo   install dependencies, build, run the main job (scripts/demo.sh)
#   make test   install dependencies, build, run every test (ctest)
# PRESET selects the CMake preset (release, debug, ci); build/<PRESET>/ holds the output.
PRESET ?= release
FUZZ_SECONDS ?= 30
BUILD_DIR := build/$(PRESET)
CTEST_ARGS ?=
# CI (CI=true in the environment) builds with warnings as errors.
CMAKE_ARGS ?= $(if $(filter true 1,$(CI)),-DSTAGE_WERROR=ON)

.PHONY: all deps configure build test demo bench fuzz cross-arm64 clean help

all: build

help:
	@echo "make demo | make test | make build | make bench | make fuzz   [PRESET=release|debug|ci]"
	@echo "make cross-arm64   arm64 sysroot + aarch64 cross build of the product (docs/cross_compiling.md)"

deps:
	@./scripts/install-deps.sh

# Configure every time (a few seconds): components and test folders that
# appeared since the last build join it; the build itself stays incremental.
configure: deps
	@cmake --preset $(PRESET) $(CMAKE_ARGS) > /dev/null || cmake --preset $(PRESET) $(CMAKE_ARGS)

build: configure
	cmake --build --preset $(PRESET)

test: build
	ctest --preset $(PRESET) $(CTEST_ARGS)

demo: build
	./scripts/demo.sh $(BUILD_DIR)

bench: build
	./scripts/run-benchmarks.sh $(BUILD_DIR)

fuzz: deps
	@[ -f build/fuzz/CMakeCache.txt ] || cmake --preset fuzz
	cmake --build --preset fuzz
	./scripts/run-fuzz.sh build/fuzz $(FUZZ_SECONDS)

# The aarch64 cross build as CI runs it: sysroot (/opt/sysroot-arm64 unless
# STAGE_AARCH64_SYSROOT), preset aarch64 in build/aarch64, qemu smoke check.
cross-arm64: deps
	./scripts/ci-cross-arm64.sh $(CMAKE_ARGS)

clean:
	rm -rf build
