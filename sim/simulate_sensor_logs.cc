// Simulate step: the IMU, GNSS and range-finder logs (sim/simulate_internal.h).
#include <cstdio>

#include "core/geodesy.h"
#include "io/geotiff.h"
#include "sim/simulate_internal.h"

namespace evortho::sim_internal {

void WriteSensorLogs(const SimulatorOptions& o, const SimScene& scene, const std::string& out_dir,
                     SimulateSummary* out) {
  const SimFlight& flight = scene.flight();
  const SimWorld& world = scene.world();
  const double duration = flight.duration_s();
  SimulateSummary& summary = *out;
  const auto imu = SimulateImu(flight, o.imu, 0, duration, o.seed);
  {
    AtomicText f(out_dir + "/imu.csv");
    f.out() << "t,wx,wy,wz,ax,ay,az\n";
    char buf[256];
    for (const SimImuSample& s : imu) {
      std::snprintf(buf, sizeof(buf), "%.6f,%.7f,%.7f,%.7f,%.6f,%.6f,%.6f\n", s.t_s, s.gyro.x(),
                    s.gyro.y(), s.gyro.z(), s.accel.x(), s.accel.y(), s.accel.z());
      f.out() << buf;
    }
    f.Commit();
  }
  const SimGnssOptions gnss_options = [&] {
    SimGnssOptions g = GnssOptionsFromName(o.gnss_noise);
    return g;
  }();
  const auto gnss = SimulateGnss(flight, gnss_options, 0, duration, o.seed);
  {
    // Grid -> WGS84: exact UTM inverse (procedural) or the raster's CRS.
    std::vector<Eigen::Vector3d> pts;
    for (const SimGnssSample& s : gnss) pts.push_back(scene.GridFromWorld(s.measured));
    std::vector<Eigen::Vector3d> lonlat;
    if (world.raster_crs().empty()) {
      const SiteFrame site(Geodetic{o.lat_deg, o.lon_deg, o.ground_height_m});
      for (const auto& p : pts) {
        const Geodetic g = site.GeodeticFromUtm(p);
        lonlat.emplace_back(g.lon_deg, g.lat_deg, g.alt_m);
      }
    } else {
      lonlat = TransformPoints(scene.crs(), "EPSG:4326", pts);
    }
    AtomicText f(out_dir + "/gnss.csv");
    f.out() << "t,lat,lon,alt,h_acc,v_acc\n";
    char buf[256];
    for (size_t i = 0; i < gnss.size(); ++i) {
      std::snprintf(buf, sizeof(buf), "%.6f,%.10f,%.10f,%.4f,%.4f,%.4f\n", gnss[i].t_s,
                    lonlat[i].y(), lonlat[i].x(), lonlat[i].z(), gnss_options.sigma_h_m,
                    gnss_options.sigma_v_m);
      f.out() << buf;
    }
    f.Commit();
  }
  const auto range = SimulateRange(flight, world, o.range, 0, duration, o.seed);
  {
    AtomicText f(out_dir + "/range.csv");
    f.out() << "t,range_m\n";
    char buf[64];
    for (const SimRangeSample& s : range) {
      std::snprintf(buf, sizeof(buf), "%.6f,%.4f\n", s.t_s, s.range_m);
      f.out() << buf;
    }
    f.Commit();
  }
  summary.imu_samples = static_cast<int64_t>(imu.size());
  summary.gnss_samples = static_cast<int64_t>(gnss.size());
  summary.range_samples = static_cast<int64_t>(range.size());
}

}  // namespace evortho::sim_internal
