// Shared assertions of the event reader tests.
#pragma once

#include <vector>

#include <gtest/gtest.h>

#include "io/event_reader.h"

namespace evortho::testing {

// Same events, in the same order, field by field.
inline void ExpectSameEvents(const std::vector<Event>& a, const std::vector<Event>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a[i].t_us, b[i].t_us) << i;
    ASSERT_EQ(a[i].x, b[i].x) << i;
    ASSERT_EQ(a[i].y, b[i].y) << i;
    ASSERT_EQ(a[i].p, b[i].p) << i;
  }
}

}  // namespace evortho::testing
