// Stage 2 (Dey et al. 2011, section 4.2.2): an RBF SVM on the standardised K3 descriptor,
// whose signed distance x to the boundary is turned into a log-likelihood ratio
// l(x) = log p+(x) / p-(x) through a look-up table. The densities are Gaussian-kernel
// estimates; the bandwidth is the smallest on a doubling ladder that makes l monotonic
// ("just large enough to make the odds monotonic").
#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <numeric>
#include <opencv2/ml.hpp>
#include <random>
#include <sstream>

#include "daa/detect.h"
#include "daa/error.h"
#include "json_int.h"

namespace daa {

namespace {

constexpr double kLlrClamp = 30.0;

// log of the Gaussian-kernel density at x (log-sum-exp: no underflow in the tails).
double log_density(const std::vector<double>& s, double x, double h) {
  double mx = -std::numeric_limits<double>::infinity();
  for (double v : s) mx = std::max(mx, -0.5 * ((x - v) / h) * ((x - v) / h));
  double acc = 0;
  for (double v : s) acc += std::exp(-0.5 * ((x - v) / h) * ((x - v) / h) - mx);
  return mx + std::log(acc) - std::log(static_cast<double>(s.size()) * h * std::sqrt(2 * M_PI));
}

void check_finite(const std::vector<double>& v, const char* name) {
  for (double x : v)
    if (!std::isfinite(x))
      throw Error(ErrorCategory::invalid_argument,
                  std::string("ScoreLut::build: ") + name + " holds a non-finite value");
}

}  // namespace

ScoreLut ScoreLut::build(const std::vector<double>& pos, const std::vector<double>& neg, int bins) {
  if (pos.empty() || neg.empty())
    throw Error(ErrorCategory::invalid_argument, "ScoreLut::build: positives (" + std::to_string(pos.size()) +
                                                     ") and negatives (" + std::to_string(neg.size()) +
                                                     ") must both be non-empty");
  if (bins < 8 || bins > 65536)
    throw Error(ErrorCategory::invalid_argument,
                "ScoreLut::build: bins = " + std::to_string(bins) + ", allowed range [8, 65536]");
  check_finite(pos, "positives");
  check_finite(neg, "negatives");
  double lo = std::min(*std::min_element(pos.begin(), pos.end()), *std::min_element(neg.begin(), neg.end()));
  double hi = std::max(*std::max_element(pos.begin(), pos.end()), *std::max_element(neg.begin(), neg.end()));
  const double span = std::max(hi - lo, 1e-6);
  lo -= 0.05 * span;
  hi += 0.05 * span;
  ScoreLut lut;
  lut.lo_ = lo;
  lut.hi_ = hi;
  std::vector<double> t(bins);
  const double h0 = span / 100.0;
  // Monotonicity is asked of the central 99% of the pooled values: a handful of outliers in
  // the far tails would otherwise force a bandwidth that flattens the whole table.
  std::vector<double> pooled(pos);
  pooled.insert(pooled.end(), neg.begin(), neg.end());
  std::sort(pooled.begin(), pooled.end());
  const double q_lo = pooled[pooled.size() / 200], q_hi = pooled[pooled.size() - 1 - pooled.size() / 200];
  for (int k = 0; k < 24; ++k) {
    const double h = h0 * std::ldexp(1.0, k);
    for (int b = 0; b < bins; ++b) {
      const double x = lo + (hi - lo) * b / (bins - 1);
      t[b] = std::clamp(log_density(pos, x, h) - log_density(neg, x, h), -kLlrClamp, kLlrClamp);
    }
    bool monotonic = true;
    for (int b = 1; b < bins && monotonic; ++b) {
      const double x = lo + (hi - lo) * b / (bins - 1);
      if (x > q_lo && x < q_hi) monotonic = t[b] >= t[b - 1] - 1e-9;
    }
    lut.bandwidth_ = h;
    if (monotonic) break;
  }
  // Outside the central range the table is held flat (a lone outlier there says nothing
  // reliable about the odds); if no bandwidth made it monotonic (classes ordered the wrong
  // way round), the running maximum still gives monotonic odds.
  int first = 0, last = bins - 1;
  while (first < bins - 1 && lo + (hi - lo) * first / (bins - 1) < q_lo) ++first;
  while (last > first && lo + (hi - lo) * last / (bins - 1) > q_hi) --last;
  for (int b = 0; b < first; ++b) t[b] = t[first];
  for (int b = last + 1; b < bins; ++b) t[b] = t[last];
  for (int b = 1; b < bins; ++b) t[b] = std::max(t[b], t[b - 1]);
  lut.table_ = std::move(t);
  return lut;
}

ScoreLut ScoreLut::from_table(double lo, double hi, double bandwidth, std::vector<double> table) {
  if (table.size() < 2 || !(hi > lo))
    throw Error(ErrorCategory::invalid_argument, "ScoreLut::from_table: needs >= 2 entries and hi > lo");
  ScoreLut l;
  l.lo_ = lo;
  l.hi_ = hi;
  l.bandwidth_ = bandwidth;
  l.table_ = std::move(table);
  return l;
}

double ScoreLut::llr(double x) const {
  if (table_.empty()) return 0.0;
  if (std::isnan(x)) return -kLlrClamp;
  const double f = (x - lo_) / (hi_ - lo_) * static_cast<double>(table_.size() - 1);
  if (f <= 0) return table_.front();
  if (f >= static_cast<double>(table_.size() - 1)) return table_.back();
  const auto i = static_cast<std::size_t>(f);
  const double a = f - static_cast<double>(i);
  return table_[i] * (1 - a) + table_[i + 1] * a;
}

// ---------------------------------------------------------------- the model

struct DAA_LOCAL CascadeModel::Impl {
  cv::Ptr<cv::ml::SVM> svm;
  std::array<double, kDescriptorSize> mean{}, scale{};
  double sign = 1.0;  ///< OpenCV's raw output sign convention, fixed so targets score > 0
  ScoreLut lut;
  int positives = 0, negatives = 0;
  double c = 0, gamma = 0;
  int trained_scales = 0;  ///< the file's stage1.scales (daa train), 0 if absent
};

CascadeModel::CascadeModel() : impl_(std::make_unique<Impl>()) {}
CascadeModel::~CascadeModel() = default;
CascadeModel::CascadeModel(CascadeModel&&) noexcept = default;
CascadeModel& CascadeModel::operator=(CascadeModel&&) noexcept = default;

bool CascadeModel::trained() const { return impl_ && impl_->svm && impl_->svm->isTrained(); }
const ScoreLut& CascadeModel::lut() const { return impl_->lut; }
int CascadeModel::trained_scales() const { return impl_->trained_scales; }

std::vector<double> CascadeModel::features(const std::array<double, kDescriptorSize>& d) const {
  std::vector<double> f(kDescriptorSize);
  for (int k = 0; k < kDescriptorSize; ++k) {
    // Log-sums of empty regions are -inf; clip everything to a sane standardised range.
    const double v = std::isfinite(d[k]) ? (d[k] - impl_->mean[k]) / impl_->scale[k] : (d[k] > 0 ? 10.0 : -10.0);
    f[k] = std::clamp(std::isnan(v) ? 0.0 : v, -10.0, 10.0);
  }
  return f;
}

double CascadeModel::decision(const std::array<double, kDescriptorSize>& d) const {
  if (!trained()) throw Error(ErrorCategory::invalid_argument, "CascadeModel::decision: the model is not trained");
  const std::vector<double> f = features(d);
  cv::Mat row(1, kDescriptorSize, CV_32F);
  for (int k = 0; k < kDescriptorSize; ++k) row.at<float>(0, k) = static_cast<float>(f[k]);
  return impl_->sign * impl_->svm->predict(row, cv::noArray(), cv::ml::StatModel::RAW_OUTPUT);
}

double CascadeModel::llr(const std::array<double, kDescriptorSize>& d) const { return impl_->lut.llr(decision(d)); }

CascadeModel CascadeModel::train(const std::vector<std::array<double, kDescriptorSize>>& desc,
                                 const std::vector<bool>& labels, std::uint64_t seed) {
  if (desc.size() != labels.size())
    throw Error(ErrorCategory::invalid_argument, "CascadeModel::train: " + std::to_string(desc.size()) +
                                                     " descriptors but " + std::to_string(labels.size()) + " labels");
  std::vector<std::size_t> pos, neg;
  for (std::size_t i = 0; i < labels.size(); ++i) (labels[i] ? pos : neg).push_back(i);
  if (pos.size() < 4 || neg.size() < 4)
    throw Error(ErrorCategory::invalid_argument, "CascadeModel::train: needs >= 4 positives and >= 4 negatives, got " +
                                                     std::to_string(pos.size()) + " and " + std::to_string(neg.size()));
  // Balance and bound the training set (the SVM is O(n^2)): at most 1500 of each class.
  std::mt19937_64 rng(seed);
  std::shuffle(pos.begin(), pos.end(), rng);
  std::shuffle(neg.begin(), neg.end(), rng);
  if (pos.size() > 1500) pos.resize(1500);
  if (neg.size() > 1500) neg.resize(1500);
  std::vector<std::size_t> use(pos);
  use.insert(use.end(), neg.begin(), neg.end());

  CascadeModel m;
  Impl& im = *m.impl_;
  // Standardisation from finite values only.
  for (int k = 0; k < kDescriptorSize; ++k) {
    double s = 0, s2 = 0;
    int n = 0;
    for (std::size_t i : use)
      if (std::isfinite(desc[i][k])) {
        s += desc[i][k];
        s2 += desc[i][k] * desc[i][k];
        ++n;
      }
    im.mean[k] = n ? s / n : 0.0;
    const double var = n ? s2 / n - im.mean[k] * im.mean[k] : 0.0;
    im.scale[k] = var > 1e-18 ? std::sqrt(var) : 1.0;
  }
  cv::Mat x(static_cast<int>(use.size()), kDescriptorSize, CV_32F), y(static_cast<int>(use.size()), 1, CV_32S);
  for (std::size_t r = 0; r < use.size(); ++r) {
    const std::vector<double> f = m.features(desc[use[r]]);
    for (int k = 0; k < kDescriptorSize; ++k) x.at<float>(static_cast<int>(r), k) = static_cast<float>(f[k]);
    y.at<int>(static_cast<int>(r)) = labels[use[r]] ? 1 : -1;
  }
  im.svm = cv::ml::SVM::create();
  im.svm->setType(cv::ml::SVM::C_SVC);
  im.svm->setKernel(cv::ml::SVM::RBF);
  im.svm->setTermCriteria(cv::TermCriteria(cv::TermCriteria::MAX_ITER + cv::TermCriteria::EPS, 20000, 1e-4));
  cv::RNG& cvrng = cv::theRNG();
  cvrng.state = seed;  // trainAuto's fold split draws from OpenCV's RNG: make it repeatable
  const auto data = cv::ml::TrainData::create(x, cv::ml::ROW_SAMPLE, y);
  im.svm->trainAuto(data, 3, cv::ml::SVM::getDefaultGrid(cv::ml::SVM::C),
                    cv::ml::ParamGrid(0.01, 2.0, 2.5));  // gamma for 19 standardised features
  im.c = im.svm->getC();
  im.gamma = im.svm->getGamma();
  // The sign convention of OpenCV's raw output: fixed so that targets score > 0.
  auto sign_of = [&](const cv::Ptr<cv::ml::SVM>& svm, const std::vector<int>& rows) {
    double mp = 0, mn = 0;
    int np = 0, nn = 0;
    for (int r : rows) {
      const double v = svm->predict(x.row(r), cv::noArray(), cv::ml::StatModel::RAW_OUTPUT);
      if (y.at<int>(r) > 0)
        mp += v, ++np;
      else
        mn += v, ++nn;
    }
    return (np ? mp / np : 0) >= (nn ? mn / nn : 0) ? 1.0 : -1.0;
  };
  std::vector<int> all(use.size());
  std::iota(all.begin(), all.end(), 0);
  im.sign = sign_of(im.svm, all);
  // The LUT's densities come from out-of-fold decision values (3 folds, same C and gamma):
  // on its own training points an SVM puts the classes at the margins, far apart, and the
  // odds would be overconfident.
  std::vector<double> dp, dn;
  for (int fold = 0; fold < 3; ++fold) {
    std::vector<int> train_rows, test_rows;
    for (int r : all) (r % 3 == fold ? test_rows : train_rows).push_back(r);
    cv::Mat fx, fy;
    for (int r : train_rows) {
      fx.push_back(x.row(r));
      fy.push_back(y.row(r));
    }
    auto svm = cv::ml::SVM::create();
    svm->setType(cv::ml::SVM::C_SVC);
    svm->setKernel(cv::ml::SVM::RBF);
    svm->setC(im.c);
    svm->setGamma(im.gamma);
    svm->setTermCriteria(im.svm->getTermCriteria());
    svm->train(fx, cv::ml::ROW_SAMPLE, fy);
    const double sg = sign_of(svm, train_rows);
    for (int r : test_rows) {
      const double v = sg * svm->predict(x.row(r), cv::noArray(), cv::ml::StatModel::RAW_OUTPUT);
      (y.at<int>(r) > 0 ? dp : dn).push_back(v);
    }
  }
  im.lut = ScoreLut::build(dp, dn);
  im.positives = static_cast<int>(pos.size());
  im.negatives = static_cast<int>(neg.size());
  return m;
}

namespace {

std::string svm_path_of(const std::string& path) {
  const std::string ext = ".json";
  if (path.size() > ext.size() && path.compare(path.size() - ext.size(), ext.size(), ext) == 0)
    return path.substr(0, path.size() - ext.size()) + ".svm.yml";
  return path + ".svm.yml";
}

std::string basename_of(const std::string& p) {
  const auto s = p.find_last_of('/');
  return s == std::string::npos ? p : p.substr(s + 1);
}

std::string dirname_of(const std::string& p) {
  const auto s = p.find_last_of('/');
  return s == std::string::npos ? std::string(".") : p.substr(0, s);
}

}  // namespace

void CascadeModel::save(const std::string& path) const {
  if (!trained())
    throw Error(ErrorCategory::invalid_argument, "CascadeModel::save('" + path + "'): the model is not trained");
  const std::string svm_path = svm_path_of(path);
  // The JSON records the SVM's file name, and JSON text is UTF-8: refuse other names before
  // writing anything (found by fuzz/fuzz_cli_args: a json type_error escaped, an empty .tmp stayed).
  try {
    (void)nlohmann::json(basename_of(svm_path)).dump();
  } catch (const nlohmann::json::exception&) {
    throw Error(ErrorCategory::invalid_argument,
                "CascadeModel::save('" + path + "'): the file name is not valid UTF-8 (the model records it in JSON)");
  }
  try {
    impl_->svm->save(svm_path);
  } catch (const cv::Exception& e) {
    throw Error(ErrorCategory::io, "cannot write SVM model '" + svm_path + "': " + e.what());
  }
  nlohmann::json j;
  j["format"] = "daa cascade model 1";
  j["svm"] = basename_of(svm_path);
  j["descriptor"] = std::vector<std::string>(descriptor_names().begin(), descriptor_names().end());
  j["mean"] = impl_->mean;
  j["scale"] = impl_->scale;
  j["sign"] = impl_->sign;
  j["svm_c"] = impl_->c;
  j["svm_gamma"] = impl_->gamma;
  j["positives"] = impl_->positives;
  j["negatives"] = impl_->negatives;
  j["lut"] = {{"lo", impl_->lut.lo()},
              {"hi", impl_->lut.hi()},
              {"bandwidth", impl_->lut.bandwidth()},
              {"llr", impl_->lut.table()}};
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    out << j.dump(1) << "\n";
    if (!out) throw Error(ErrorCategory::io, "cannot write model '" + path + "'");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw Error(ErrorCategory::io, "cannot write model '" + path + "'");
}

CascadeModel CascadeModel::load(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw Error(ErrorCategory::io, "cannot open model '" + path + "'");
  CascadeModel m;
  Impl& im = *m.impl_;
  std::string svm_path;
  try {
    const nlohmann::json j = nlohmann::json::parse(in);
    if (j.at("format").get<std::string>() != "daa cascade model 1")
      throw Error(ErrorCategory::io,
                  "model '" + path + "': unknown format '" + j.at("format").get<std::string>() + "'");
    im.mean = j.at("mean").get<std::array<double, kDescriptorSize>>();
    im.scale = j.at("scale").get<std::array<double, kDescriptorSize>>();
    im.sign = j.at("sign").get<double>();
    im.c = j.value("svm_c", 0.0);
    im.gamma = j.value("svm_gamma", 0.0);
    im.positives = detail::json_int_or(j, "positives", 0);
    im.negatives = detail::json_int_or(j, "negatives", 0);
    if (const auto s = j.find("stage1"); s != j.end() && s->is_object())
      im.trained_scales = detail::json_int_or(*s, "scales", 0);
    const auto& l = j.at("lut");
    im.lut = ScoreLut::from_table(l.at("lo").get<double>(), l.at("hi").get<double>(), l.at("bandwidth").get<double>(),
                                  l.at("llr").get<std::vector<double>>());
    svm_path = dirname_of(path) + "/" + j.at("svm").get<std::string>();
  } catch (const nlohmann::json::exception& e) {
    throw Error(ErrorCategory::io, "model '" + path + "' is not a daa cascade model: " + e.what());
  } catch (const Error& e) {
    throw Error(ErrorCategory::io, "model '" + path + "': " + e.what());
  }
  try {
    im.svm = cv::ml::SVM::load(svm_path);
  } catch (const cv::Exception& e) {
    throw Error(ErrorCategory::io, "model '" + path + "': cannot read SVM '" + svm_path + "': " + e.what());
  }
  if (!im.svm || !im.svm->isTrained() || im.svm->getVarCount() != kDescriptorSize)
    throw Error(ErrorCategory::io, "model '" + path + "': SVM '" + svm_path + "' is not a trained 19-feature SVM");
  return m;
}

}  // namespace daa
