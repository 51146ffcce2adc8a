// make_invalid_events IN.h5 OUT.h5 [N]: copies an M3ED-layout event file and
// makes every N-th event invalid (alternately x beyond the sensor width and
// polarity 5), for scripts/reliability_cases.sh. The library's writer refuses
// such events, so the datasets are patched through HDF5 afterwards.
#include <hdf5.h>

#include <cstdio>
#include <string>
#include <vector>

#include "io/event_reader.h"
#include "io/events_h5.h"

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: make_invalid_events IN.h5 OUT.h5 [N]\n");
    return 2;
  }
  const int every = argc > 3 ? std::stoi(argv[3]) : 100;
  auto reader = evortho::OpenEventReader(argv[1]);
  const evortho::EventStreamInfo info = reader->Info();
  std::vector<evortho::Event> all;
  reader->ReadWindow(info.t_first_us, info.t_last_us + 1, &all);
  evortho::EventsH5WriterOptions wo;
  wo.compression = evortho::EventsH5WriterOptions::Compression::kNone;
  evortho::WriteEventsH5(argv[2], all, info.geometry, wo, reader->Triggers());
  std::vector<uint16_t> x(all.size());
  std::vector<int8_t> p(all.size());
  int64_t outside = 0, bad_p = 0;
  for (size_t i = 0; i < all.size(); ++i) {
    x[i] = all[i].x;
    p[i] = all[i].p;
    if (i % every != 0) continue;
    if ((i / every) % 2 == 0) {
      x[i] = static_cast<uint16_t>(info.geometry.width + 7);
      ++outside;
    } else {
      p[i] = 5;
      ++bad_p;
    }
  }
  const hid_t f = H5Fopen(argv[2], H5F_ACC_RDWR, H5P_DEFAULT);
  const hid_t dx = H5Dopen2(f, "/prophesee/left/x", H5P_DEFAULT);
  const hid_t dp = H5Dopen2(f, "/prophesee/left/p", H5P_DEFAULT);
  const bool ok = f >= 0 && dx >= 0 && dp >= 0 &&
                  H5Dwrite(dx, H5T_NATIVE_UINT16, H5S_ALL, H5S_ALL, H5P_DEFAULT, x.data()) >= 0 &&
                  H5Dwrite(dp, H5T_NATIVE_INT8, H5S_ALL, H5S_ALL, H5P_DEFAULT, p.data()) >= 0;
  H5Dclose(dp);
  H5Dclose(dx);
  H5Fclose(f);
  std::printf("%s: %zu events, %lld with x beyond the %d-px width, %lld with p = 5\n", argv[2],
              all.size(), static_cast<long long>(outside), info.geometry.width,
              static_cast<long long>(bad_p));
  return ok ? 0 : 1;
}
