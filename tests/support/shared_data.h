// Locating ../shared/data for tests. A fresh clone has no ../shared: tests that need it call
// INBETWEEN_REQUIRE_SHARED_DATA() and are skipped with a message saying what is missing.
#pragma once

#include <filesystem>
#include <string>

#include <gtest/gtest.h>

namespace inbetween::testing {

inline std::filesystem::path shared_data_dir() {
  return std::filesystem::path(INBETWEEN_SHARED_DIR) / "data";
}

inline bool shared_data_present() { return std::filesystem::is_directory(shared_data_dir()); }

}  // namespace inbetween::testing

#define INBETWEEN_REQUIRE_SHARED_DATA()                                                     \
  do {                                                                                      \
    if (!::inbetween::testing::shared_data_present()) {                                     \
      GTEST_SKIP() << "shared test data not found at "                                      \
                   << ::inbetween::testing::shared_data_dir()                               \
                   << " (it sits beside the repository on CI and developer machines)";      \
    }                                                                                       \
  } while (0)
