#include "core/error.h"

#include <gtest/gtest.h>

#include <string>

namespace evortho {
namespace {

int CheckedHalf(int n) {
  EVORTHO_CHECK(n % 2 == 0);
  return n / 2;
}

// A broken invariant inside the library throws (an embedding program can
// report it and carry on) instead of aborting the process.
TEST(Error, CheckThrowsInternalErrorNamingTheCondition) {
  EXPECT_EQ(CheckedHalf(4), 2);
  try {
    CheckedHalf(3);
    FAIL() << "EVORTHO_CHECK did not throw";
  } catch (const InternalError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("n % 2 == 0"), std::string::npos) << what;
    EXPECT_NE(what.find("error_test.cc"), std::string::npos) << what;
    EXPECT_NE(e.field().find("line "), std::string::npos) << e.field();
  }
  EXPECT_THROW(CheckedHalf(5), Error);
}

TEST(Error, MessageNamesFileAndField) {
  const Error e("bad number", "gnss.csv", "row 3, column lat");
  EXPECT_STREQ(e.what(), "gnss.csv: row 3, column lat: bad number");
  EXPECT_EQ(e.message(), "bad number");
}

}  // namespace
}  // namespace evortho
