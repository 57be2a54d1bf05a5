// Locating the shared test data (the public glTF models, BVH files and oracle samples). A fresh
// clone has no ../shared: tests that need it call INBETWEEN_REQUIRE_SHARED_DATA() and are skipped
// with a message saying where they looked and how to point them elsewhere.
//
// Where: $INBETWEEN_DATA_DIR when it is set (read when the test runs, so one build can be pointed
// at another copy), else INBETWEEN_SHARED_DIR/data, where INBETWEEN_SHARED_DIR is the CMake cache
// variable of that name (../shared beside the repository by default).
#pragma once

#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace inbetween::testing {

inline std::filesystem::path shared_data_dir() {
  if (const char* dir = std::getenv("INBETWEEN_DATA_DIR"); dir != nullptr && *dir != '\0') {
    return dir;
  }
  return std::filesystem::path(INBETWEEN_SHARED_DIR) / "data";
}

// The folder counts as present when it holds the models: a folder that exists but is empty (a
// mount point, a half-made copy) skips the tests rather than failing them on missing files.
inline bool shared_data_present() {
  return std::filesystem::is_directory(shared_data_dir() / "gltf");
}

}  // namespace inbetween::testing

#define INBETWEEN_REQUIRE_SHARED_DATA()                                                    \
  do {                                                                                     \
    if (!::inbetween::testing::shared_data_present()) {                                    \
      GTEST_SKIP()                                                                         \
          << "shared test data not found at " << ::inbetween::testing::shared_data_dir()   \
          << " (no gltf/ folder); set INBETWEEN_DATA_DIR to the data folder, or "          \
             "configure with -DINBETWEEN_SHARED_DIR=DIR for DIR/data (README: Test data)"; \
    }                                                                                      \
  } while (0)
