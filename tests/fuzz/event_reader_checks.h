// Drives an EventReader the way the pipeline does (Info, windows forward,
// one step back, triggers) and checks what every reader promises.
#pragma once

#include <algorithm>
#include <string>
#include <vector>

#include "io/event_reader.h"
#include "tests/fuzz/fuzz_util.h"

namespace evortho::fuzz {

inline void CheckWindow(const std::vector<Event>& events, int64_t t0, int64_t t1) {
  for (size_t i = 0; i < events.size(); ++i) {
    if (events[i].t_us < t0 || events[i].t_us >= t1) Fail("event outside its window");
    if (i > 0 && events[i].t_us < events[i - 1].t_us) Fail("window not sorted by time");
  }
}

inline void ExerciseEventReader(EventReader* reader) {
  const EventStreamInfo info = reader->Info();
  if (info.num_events < -1) Fail("negative event count");
  const std::vector<Trigger> triggers = reader->Triggers();
  for (size_t i = 1; i < triggers.size(); ++i)
    if (triggers[i].t_us < triggers[i - 1].t_us) Fail("triggers not sorted");
  if (info.num_events <= 0) return;
  if (info.t_last_us < info.t_first_us) Fail("t_last before t_first");
  // Bounded: at most 8 windows over the range, then one back to the start.
  const int64_t t0 = info.t_first_us;
  const int64_t span = info.t_last_us - info.t_first_us + 1;
  const int64_t step = std::max<int64_t>(1, span / 8 + 1);
  int64_t total = 0;
  std::vector<Event> events;
  for (int k = 0; k < 9; ++k) {
    const int64_t a = t0 + k * step, b = a + step;
    if (a > info.t_last_us) break;
    events.clear();
    reader->ReadWindow(a, b, &events);
    CheckWindow(events, a, b);
    total += static_cast<int64_t>(events.size());
  }
  if (total > info.num_events) Fail("windows returned more events than Info() counted");
  events.clear();
  reader->ReadWindow(t0, t0 + step, &events);
  CheckWindow(events, t0, t0 + step);
  const EventDefects defects = reader->Defects();
  (void)defects.Describe(info.geometry);
}

}  // namespace evortho::fuzz
