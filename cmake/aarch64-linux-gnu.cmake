# Cross-compiling for 64-bit ARM Linux with Debian's cross toolchain (g++-aarch64-linux-gnu) and
# its arm64 libraries installed by multiarch (dpkg --add-architecture arm64; libhwy-dev:arm64, …),
# running the binaries it builds under qemu-user. scripts/test-aarch64 uses it:
#   cmake -S . -B build/aarch64 -DCMAKE_TOOLCHAIN_FILE=cmake/aarch64-linux-gnu.cmake
set(CMAKE_SYSTEM_NAME Linux)
set(CMAKE_SYSTEM_PROCESSOR aarch64)
set(CMAKE_C_COMPILER aarch64-linux-gnu-gcc)
set(CMAKE_CXX_COMPILER aarch64-linux-gnu-g++)
# Multiarch: find_package and find_library look in /usr/lib/aarch64-linux-gnu (the arm64
# packages), never in the host's /usr/lib/x86_64-linux-gnu; arch-independent headers and CMake
# packages (GLM, nlohmann-json, CLI11, Asio) are shared with the host in /usr/include and /usr/share.
set(CMAKE_LIBRARY_ARCHITECTURE aarch64-linux-gnu)
# Programs the build runs (flatc) are the host's.
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
# gtest_discover_tests and ctest run the test binaries through qemu; the arm64 loader and
# libraries are where multiarch put them (/lib/ld-linux-aarch64.so.1, /usr/lib/aarch64-linux-gnu).
find_program(INBETWEEN_QEMU_AARCH64 qemu-aarch64 REQUIRED)
set(CMAKE_CROSSCOMPILING_EMULATOR ${INBETWEEN_QEMU_AARCH64})
