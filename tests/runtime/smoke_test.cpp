#include <gtest/gtest.h>

#include "inbetween/reference_evaluator.h"

TEST(Smoke, LinearTrackMidpoint) {
  const float times[] = {0.0f, 2.0f};
  const float values[] = {1.0f, 3.0f};
  auto track = inbetween::Track::make(inbetween::ValueType::kFloat,
                                      inbetween::Interpolation::kLinear, times, values);
  ASSERT_TRUE(track.ok()) << track.error().message;
  float out[1];
  inbetween::reference::sample_track(*track, 0.5, out);
  EXPECT_FLOAT_EQ(out[0], 1.5f);
}
