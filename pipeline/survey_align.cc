// One similarity per part from the shared images (see survey_align.h).
#include "pipeline/survey_align.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

#include <Eigen/Dense>
#include <nlohmann/json.hpp>

#include "core/error.h"
#include "core/logging.h"
#include "core/statistics.h"
#include "io/csv.h"
#include "io/frames_folder.h"
#include "io/image_io.h"
#include "pipeline/survey_plan.h"

namespace evortho {
namespace fs = std::filesystem;

bool PartAlignOptions::Check(std::string* error) const {
  if (!(gnss_weight >= 0) || !std::isfinite(gnss_weight) || !std::isfinite(huber_m) ||
      fixed_part < -1) {
    if (error)
      *error =
          "align: the GNSS weight must be finite and >= 0, the Huber threshold finite, the fixed "
          "part -1 (GNSS mean) or a part index";
    return false;
  }
  return true;
}

Eigen::Vector2d PartTransform::Apply(const Eigen::Vector2d& x) const {
  const Eigen::Vector2d d = x - ref_m;
  return ref_m + Eigen::Vector2d(a * d.x() - b * d.y(), b * d.x() + a * d.y()) + t_m;
}

Eigen::Vector2d PartTransform::Inverse(const Eigen::Vector2d& x) const {
  const Eigen::Vector2d d = x - ref_m - t_m;
  const double s2 = a * a + b * b;
  return ref_m + Eigen::Vector2d(a * d.x() + b * d.y(), -b * d.x() + a * d.y()) / s2;
}

double PartTransform::scale() const { return std::hypot(a, b); }
double PartTransform::yaw_rad() const { return std::atan2(b, a); }

std::string PartAlignModelName(PartAlignModel model) {
  switch (model) {
    case PartAlignModel::kNone:
      return "none";
    case PartAlignModel::kTranslation:
      return "translation";
    case PartAlignModel::kSimilarity:
      return "similarity";
  }
  return "none";
}

namespace {

PartAlignModel ParseModel(const std::string& name, const std::string& path) {
  for (PartAlignModel m :
       {PartAlignModel::kNone, PartAlignModel::kTranslation, PartAlignModel::kSimilarity})
    if (PartAlignModelName(m) == name) return m;
  throw Error("unknown alignment model '" + name + "'", path, "model");
}

// One observation row pair (x and y) of part k at centre c: J_k(c) p_k.
struct Linear {
  int unknowns_per_part = 0;
  std::vector<Eigen::Vector2d> ref;
  std::vector<double> radius;
  // Jacobian (2 x unknowns_per_part) of S_k(c) with respect to p_k.
  Eigen::Matrix<double, 2, 4> J(int k, const Eigen::Vector2d& c) const {
    Eigen::Matrix<double, 2, 4> j = Eigen::Matrix<double, 2, 4>::Zero();
    j(0, 0) = j(1, 1) = 1;
    const Eigen::Vector2d d = (c - ref[k]) / radius[k];
    j(0, 2) = d.x();
    j(0, 3) = -d.y();
    j(1, 2) = d.y();
    j(1, 3) = d.x();
    return j;
  }
};

struct SharedObs {
  int a = 0, b = 0;
  Eigen::Vector2d ca, cb;
};

struct GnssObs {
  int k = 0;
  Eigen::Vector2d c, g;
};

PartTransform ToTransform(const Linear& lin, int k, const Eigen::VectorXd& p) {
  PartTransform t;
  t.ref_m = lin.ref[k];
  const int n = lin.unknowns_per_part;
  t.t_m = Eigen::Vector2d(p(k * n), p(k * n + 1));
  if (n == 4) {
    t.a = 1 + p(k * n + 2) / lin.radius[k];
    t.b = p(k * n + 3) / lin.radius[k];
  }
  return t;
}

// Normal equations over all observations with the given shared weights.
Eigen::VectorXd SolveOnce(const Linear& lin, int num_parts, const std::vector<SharedObs>& shared,
                          const std::vector<double>& w_shared, const std::vector<GnssObs>& gnss,
                          double w_gnss, int fixed_part) {
  const int n = lin.unknowns_per_part, m = num_parts * n;
  Eigen::MatrixXd A = Eigen::MatrixXd::Identity(m, m) * 1e-9;  // keeps an unconstrained part put
  Eigen::VectorXd rhs = Eigen::VectorXd::Zero(m);
  auto add = [&](int ka, const Eigen::MatrixXd& ja, int kb, const Eigen::MatrixXd& jb,
                 const Eigen::Vector2d& y, double w) {
    A.block(ka * n, ka * n, n, n) += w * ja.transpose() * ja;
    rhs.segment(ka * n, n) += w * ja.transpose() * y;
    if (kb < 0) return;
    A.block(kb * n, kb * n, n, n) += w * jb.transpose() * jb;
    A.block(ka * n, kb * n, n, n) -= w * ja.transpose() * jb;
    A.block(kb * n, ka * n, n, n) -= w * jb.transpose() * ja;
    rhs.segment(kb * n, n) -= w * jb.transpose() * y;
  };
  for (size_t i = 0; i < shared.size(); ++i) {
    const SharedObs& o = shared[i];
    // S_a(ca) - S_b(cb) = 0  ->  J_a p_a - J_b p_b = cb - ca.
    add(o.a, lin.J(o.a, o.ca).leftCols(n), o.b, lin.J(o.b, o.cb).leftCols(n), o.cb - o.ca,
        w_shared[i]);
  }
  for (const GnssObs& o : gnss)
    add(o.k, lin.J(o.k, o.c).leftCols(n), -1, Eigen::MatrixXd(), o.g - o.c, w_gnss);
  if (fixed_part < 0) return A.ldlt().solve(rhs);
  // The fixed part's unknowns are zero: solve for the others only.
  std::vector<int> free;
  for (int i = 0; i < m; ++i)
    if (i / n != fixed_part) free.push_back(i);
  Eigen::VectorXd p = Eigen::VectorXd::Zero(m);
  const Eigen::MatrixXd a_free = A(free, free);
  const Eigen::VectorXd rhs_free = rhs(free);
  const Eigen::VectorXd sol = a_free.ldlt().solve(rhs_free);
  for (size_t i = 0; i < free.size(); ++i) p(free[i]) = sol(i);
  return p;
}

void Residuals(const std::vector<SharedObs>& shared, const std::vector<PartTransform>& t,
               std::vector<double>* r) {
  r->clear();
  for (const SharedObs& o : shared) r->push_back((t[o.a].Apply(o.ca) - t[o.b].Apply(o.cb)).norm());
}

}  // namespace

PartAlignment SolvePartAlignment(const PartAlignOptions& options, const PartCentres& centres,
                                 const std::map<std::string, Eigen::Vector2d>& gnss_m) {
  std::string why;
  if (!options.Check(&why)) throw Error(why, "", "align options");
  const int num_parts = static_cast<int>(centres.size());
  if (options.fixed_part >= num_parts)
    throw Error(Str() << "the fixed part " << options.fixed_part << " is not in the plan (0.."
                      << num_parts - 1 << ")",
                "", "--fix-part");
  PartAlignment out;
  out.model = options.model;
  out.transforms.assign(num_parts, PartTransform());
  Linear lin;
  lin.unknowns_per_part = options.model == PartAlignModel::kSimilarity ? 4 : 2;
  for (int k = 0; k < num_parts; ++k) {
    Eigen::Vector2d mean = Eigen::Vector2d::Zero();
    for (const auto& [name, c] : centres[k]) mean += c / centres[k].size();
    double r2 = 0;
    for (const auto& [name, c] : centres[k]) r2 += (c - mean).squaredNorm() / centres[k].size();
    lin.ref.push_back(mean);
    lin.radius.push_back(std::max(1.0, std::sqrt(r2)));
    out.transforms[k].ref_m = mean;
  }
  std::vector<SharedObs> shared;
  for (int a = 0; a < num_parts; ++a)
    for (const auto& [name, ca] : centres[a])
      for (int b = a + 1; b < num_parts; ++b) {
        const auto it = centres[b].find(name);
        if (it != centres[b].end()) shared.push_back({a, b, ca, it->second});
      }
  std::vector<GnssObs> gnss;
  for (int k = 0; k < num_parts; ++k)
    for (const auto& [name, c] : centres[k]) {
      const auto it = gnss_m.find(name);
      if (it != gnss_m.end()) gnss.push_back({k, c, it->second});
    }
  out.shared_pairs = static_cast<int>(shared.size());
  out.gnss_images = static_cast<int>(gnss.size());
  std::vector<double> r;
  Residuals(shared, out.transforms, &r);
  out.before_median_m = Median(r, 0);
  out.before_max_m = r.empty() ? 0 : *std::max_element(r.begin(), r.end());
  if (options.model != PartAlignModel::kNone && (!shared.empty() || !gnss.empty())) {
    std::vector<double> w(shared.size(), 1.0);
    const int passes = options.huber_m > 0 ? 4 : 1;
    for (int pass = 0; pass < passes; ++pass) {
      const Eigen::VectorXd p =
          SolveOnce(lin, num_parts, shared, w, gnss, options.gnss_weight, options.fixed_part);
      for (int k = 0; k < num_parts; ++k) out.transforms[k] = ToTransform(lin, k, p);
      Residuals(shared, out.transforms, &r);
      for (size_t i = 0; i < r.size(); ++i)
        w[i] = r[i] <= options.huber_m ? 1.0 : options.huber_m / r[i];
    }
  }
  out.after_median_m = Median(r, 0);
  out.after_max_m = r.empty() ? 0 : *std::max_element(r.begin(), r.end());
  return out;
}

namespace {

std::string AlignPath(const std::string& plan_dir) { return plan_dir + "/part_align.json"; }

// SfM-posed camera centres of a built part (plan UTM).
std::map<std::string, Eigen::Vector2d> ReadPartCentres(const std::string& plan_dir, int part) {
  const std::string dir = PlanPartDir(plan_dir, part);
  if (!fs::exists(dir + "/part.json"))
    throw Error(Str() << "part " << part << " is not built (run evortho build-part " << plan_dir
                      << " " << part << ")",
                dir + "/part.json");
  const CsvTable t = CsvTable::Read(dir + "/poses.csv");
  const int cf = t.Column("file"), ce = t.Column("easting"), cn = t.Column("northing");
  const int cs = t.HasColumn("source") ? t.Column("source") : -1;
  std::map<std::string, Eigen::Vector2d> out;
  for (size_t r = 0; r < t.NumRows(); ++r)
    if (cs < 0 || t.GetString(r, cs) == "sfm")
      out[t.GetString(r, cf)] = Eigen::Vector2d(t.GetDouble(r, ce), t.GetDouble(r, cn));
  return out;
}

void WriteAlignment(const PartAlignment& a, const std::string& path) {
  nlohmann::json parts = nlohmann::json::array();
  for (const PartTransform& t : a.transforms)
    parts.push_back({{"ref_m", {t.ref_m.x(), t.ref_m.y()}},
                     {"a", t.a},
                     {"b", t.b},
                     {"t_m", {t.t_m.x(), t.t_m.y()}},
                     {"scale", t.scale()},
                     {"yaw_deg", t.yaw_rad() * 180 / M_PI}});
  const nlohmann::json j = {
      {"model", PartAlignModelName(a.model)},
      {"parts", parts},
      {"shared_pairs", a.shared_pairs},
      {"gnss_images", a.gnss_images},
      {"before", {{"median_m", a.before_median_m}, {"max_m", a.before_max_m}}},
      {"after", {{"median_m", a.after_median_m}, {"max_m", a.after_max_m}}}};
  WriteTextFileAtomic(path, j.dump(1) + "\n");
}

}  // namespace

PartAlignment AlignParts(const PartAlignOptions& options, const std::string& plan_dir) {
  const SurveyPlan plan = ReadSurveyPlan(plan_dir);
  PartCentres centres;
  for (const PlanPart& p : plan.parts) centres.push_back(ReadPartCentres(plan_dir, p.index));
  std::map<std::string, Eigen::Vector2d> gnss;
  if (options.model != PartAlignModel::kNone && options.gnss_weight > 0) {
    FramesFolderOptions in;
    in.gnss_path = plan.gnss_path;
    in.camera_path = plan.camera_path;
    in.verify_pixels = false;
    const Scene scene = LoadFramesFolder(plan.frames_dir, in);
    for (const Image& im : scene.images)
      if (im.prior.valid)
        gnss[im.name] = scene.site.UtmFromEnu(im.prior.position_in_world).head<2>();
  }
  const PartAlignment a = SolvePartAlignment(options, centres, gnss);
  WriteAlignment(a, AlignPath(plan_dir));
  LogInfo("align", Str() << PartAlignModelName(a.model) << " per part from " << a.shared_pairs
                         << " shared images and " << a.gnss_images
                         << " GNSS positions; shared-image residual median " << a.before_median_m
                         << " m -> " << a.after_median_m << " m (max " << a.before_max_m << " -> "
                         << a.after_max_m << " m)");
  return a;
}

PartAlignment ReadOrAlignParts(const std::string& plan_dir) {
  const std::string path = AlignPath(plan_dir);
  std::ifstream in(path);
  if (!in) return AlignParts(PartAlignOptions(), plan_dir);
  PartAlignment a;
  try {
    nlohmann::json j;
    in >> j;
    a.model = ParseModel(j.at("model").get<std::string>(), path);
    for (const auto& p : j.at("parts")) {
      PartTransform t;
      t.ref_m = Eigen::Vector2d(p.at("ref_m").at(0), p.at("ref_m").at(1));
      t.a = p.at("a").get<double>();
      t.b = p.at("b").get<double>();
      t.t_m = Eigen::Vector2d(p.at("t_m").at(0), p.at("t_m").at(1));
      if (!(t.scale() > 0.5 && t.scale() < 2))
        throw Error("a part's scale is not near 1", path, "parts.a");
      a.transforms.push_back(t);
    }
    a.shared_pairs = j.at("shared_pairs").get<int>();
    a.gnss_images = j.at("gnss_images").get<int>();
    a.before_median_m = j.at("before").at("median_m").get<double>();
    a.before_max_m = j.at("before").at("max_m").get<double>();
    a.after_median_m = j.at("after").at("median_m").get<double>();
    a.after_max_m = j.at("after").at("max_m").get<double>();
  } catch (const nlohmann::json::exception& e) {
    throw Error(std::string("not a part alignment file: ") + e.what(), path);
  }
  return a;
}

}  // namespace evortho
