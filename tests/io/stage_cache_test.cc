#include "io/stage_cache.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "tests/testing/testing.h"

namespace evortho {
namespace {
namespace fs = std::filesystem;

constexpr char kMagic[9] = "EVTEST01";

TEST(StageCache, RoundTripStaleTruncatedLongAndDamagedFiles) {
  testing::TempDir dir;
  const std::string path = dir.Join("sub/c.bin");
  CacheWriter w;
  w.Put<int32_t>(7);
  w.PutString("pairs");
  w.PutVector(std::vector<double>{1.5, -2.25});
  WriteStageCache(path, kMagic, 42, w.bytes());
  for (const auto& e : fs::directory_iterator(dir.Join("sub")))
    EXPECT_EQ(e.path().filename(), "c.bin");  // no temporary left

  std::string payload, why;
  ASSERT_EQ(ReadStageCache(path, kMagic, 42, &payload, &why), CacheReadOutcome::kOk);
  CacheReader r(payload);
  EXPECT_EQ(r.Get<int32_t>(), 7);
  EXPECT_EQ(r.GetString(), "pairs");
  EXPECT_EQ(r.GetVector<double>(), (std::vector<double>{1.5, -2.25}));
  EXPECT_TRUE(r.ok() && r.AtEnd());
  EXPECT_FALSE(r.Get<int32_t>() != 0 || r.ok());  // past the end: zero, not ok

  EXPECT_EQ(ReadStageCache(dir.Join("none.bin"), kMagic, 42, &payload), CacheReadOutcome::kMissing);
  EXPECT_EQ(ReadStageCache(path, kMagic, 43, &payload, &why), CacheReadOutcome::kStale);
  EXPECT_EQ(ReadStageCache(path, "EVOTHER1", 42, &payload, &why), CacheReadOutcome::kCorrupt);

  const std::string bytes = testing::ReadTextFile(path);
  auto with = [&](const std::string& content) {
    testing::WriteTextFile(path, content);
    return ReadStageCache(path, kMagic, 42, &payload, &why);
  };
  EXPECT_EQ(with(bytes.substr(0, bytes.size() - 1)), CacheReadOutcome::kCorrupt);
  EXPECT_NE(why.find("length"), std::string::npos) << why;
  EXPECT_EQ(with(bytes.substr(0, 10)), CacheReadOutcome::kCorrupt);
  EXPECT_EQ(with(bytes + "x"), CacheReadOutcome::kCorrupt);
  std::string flipped = bytes;
  flipped[flipped.size() - 3] ^= 1;
  EXPECT_EQ(with(flipped), CacheReadOutcome::kCorrupt);
  EXPECT_EQ(why, "checksum mismatch");
  EXPECT_EQ(with(bytes), CacheReadOutcome::kOk);
}

TEST(StageCache, ReaderRefusesCountsBeyondTheData) {
  CacheWriter w;
  w.Put<uint64_t>(1'000'000'000);  // a count no payload of 8 bytes can hold
  CacheReader r(w.bytes());
  EXPECT_TRUE(r.GetVector<double>().empty());
  EXPECT_FALSE(r.ok());
  CacheReader r2(w.bytes());
  EXPECT_EQ(r2.GetCount(1), 0u);
  EXPECT_FALSE(r2.ok());
}

TEST(StageCache, KeyChangesWithEveryValue) {
  CacheKeyBuilder a, b, c;
  a.Add(0.8);
  b.Add(0.75);
  c.Add(0.8);
  EXPECT_NE(a.value(), b.value());
  EXPECT_EQ(a.value(), c.value());
  c.Add(std::string("x"));
  EXPECT_NE(a.value(), c.value());
}

}  // namespace
}  // namespace evortho
