#include "pihyst/runtime/sim_plant.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "pihyst/model.hpp"
#include "pihyst/text/number_text.hpp"
#include "pihyst/driver/config_error.hpp"
#include "pihyst/paper.hpp"
#include "pihyst/weight_law.hpp"

namespace pihyst::runtime {
namespace {

constexpr double kTwoPi = 6.283185307179586476925286766559;

[[noreturn]] void bad(const std::string& field, double value, const std::string& why) {
  throw driver::ConfigError("backend.sim." + field, value, why);
}

// An array field whose length does not match: no single value to show.
[[noreturn]] void bad_length(const char* field, std::size_t have, std::size_t expected, const char* why) {
  throw driver::ConfigError(std::string("backend.sim.") + field, "",
                    "has " + std::to_string(have) + " elements, expected " + std::to_string(expected) + why);
}

void require(const Error& e) {
  if (e) throw driver::ConfigError::from(e);
}

std::uint64_t splitmix64(std::uint64_t& s) noexcept {
  std::uint64_t z = (s += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

std::uint64_t rotl(std::uint64_t x, int k) noexcept { return (x << k) | (x >> (64 - k)); }

}  // namespace

const char* fault_kind_name(FaultKind k) noexcept {
  switch (k) {
    case FaultKind::none: return "none";
    case FaultKind::sensor_dropout: return "sensor_dropout";
    case FaultKind::nan_reading: return "nan_reading";
    case FaultKind::stuck_dac: return "stuck_dac";
    case FaultKind::late_samples: return "late_samples";
    case FaultKind::driver_error: return "driver_error";
  }
  return "unknown";
}

void plant_creep_spectrum(const PlantCreepConfig& c, std::vector<double>& time_constants, std::vector<double>& weights) {
  time_constants.clear();
  weights.clear();
  if (!c.enabled) return;
  // sum_i w_i (1 - e^(-t/tau_i)) with tau log-spaced and w = a dlog10(tau) approximates
  // a integral (1 - e^(-t/tau)) dlog10(tau) = a log10(t e^gamma / tau_first) inside the
  // band (math.md §8.6): the first tau sits at e^gamma min_time_s.
  const double euler_gamma = 0.57721566490153286061;
  const double a = c.percent_per_decade / 100.0, m = static_cast<double>(c.per_decade);
  const double decades = std::log10(c.max_time_s / c.min_time_s);
  const auto n = static_cast<std::size_t>(std::ceil(decades * m - 1e-9)) + 1;
  for (std::size_t i = 0; i < n; ++i) {
    time_constants.push_back(std::exp(euler_gamma) * c.min_time_s * std::pow(10.0, static_cast<double>(i) / m));
    weights.push_back(i == 0 || i + 1 == n ? a / (2 * m) : a / m);
  }
}

driver::OutputRange effective_output_range(const SimPlantConfig& c) noexcept {
  return {std::max(c.dac_min_v, c.amplifier_min_v / c.amplifier_gain), std::min(c.dac_max_v, c.amplifier_max_v / c.amplifier_gain)};
}

SimPlantConfig SimPlantConfig::defaults() {
  SimPlantConfig c;
  const auto& r = paper::sec3d_thresholds;
  const auto& w = paper::sec3d_weights;
  c.play_thresholds.assign(r.begin(), r.end());
  c.weight_alpha.assign(w.begin(), w.end());
  c.weight_beta.assign(w.size(), 0.0);
  // w_0(v) = 0.4 + beta_0 v reaches the paper's -1.603 at v_ref = 160 V/s; w_1 takes the
  // opposite change so that S_1 and every later S_k stay the paper's.
  const double v_ref = 160.0, w0_static = 0.4;
  const double beta0 = (w[0] - w0_static) / v_ref;
  c.weight_alpha[0] = w0_static;
  c.weight_beta[0] = beta0;
  c.weight_alpha[1] = w[1] + (w[0] - w0_static);
  c.weight_beta[1] = -beta0;
  c.dz_thresholds.assign(paper::sec3d_dz_thresholds.begin(), paper::sec3d_dz_thresholds.end());
  c.dz_weights.assign(paper::sec3d_dz_weights.begin(), paper::sec3d_dz_weights.end());
  return c;
}

void SimPlantConfig::validate() const {
  auto finite_pos = [](const char* f, double v) {
    if (!(std::isfinite(v) && v > 0)) bad(f, v, "must be a finite number > 0");
  };
  if (dac_bits < 2 || dac_bits > 24) bad("dac_bits", dac_bits, "must be an integer in [2, 24]");
  if (adc_bits < 2 || adc_bits > 24) bad("adc_bits", adc_bits, "must be an integer in [2, 24]");
  if (!std::isfinite(dac_min_v)) bad("dac_min_v", dac_min_v, "must be finite");
  if (!(std::isfinite(dac_max_v) && dac_max_v > dac_min_v)) bad("dac_max_v", dac_max_v, "must be finite and > dac_min_v");
  finite_pos("amplifier_gain", amplifier_gain);
  if (!std::isfinite(amplifier_min_v)) bad("amplifier_min_v", amplifier_min_v, "must be finite");
  if (!(std::isfinite(amplifier_max_v) && amplifier_max_v > amplifier_min_v))
    bad("amplifier_max_v", amplifier_max_v, "must be finite and > amplifier_min_v");
  if (!(effective_output_range(*this).max_v > effective_output_range(*this).min_v))
    bad("amplifier_max_v", amplifier_max_v, "leaves no usable D/A range: amplifier range / gain must overlap the D/A range");
  // The model's own checks (model.hpp), under the configuration's field names.
  require(detail::check_ordered_thresholds<double>(play_thresholds, "backend.sim.play_thresholds"));
  const std::size_t n = play_thresholds.size();
  if (weight_alpha.size() != n) bad_length("weight_alpha", weight_alpha.size(), n, " (one per play threshold)");
  if (weight_beta.size() != n) bad_length("weight_beta", weight_beta.size(), n, " (one per play threshold)");
  require(detail::check_finite<double>(weight_alpha, "backend.sim.weight_alpha"));
  require(detail::check_finite<double>(weight_beta, "backend.sim.weight_beta"));
  require(detail::check_ordered_thresholds<double>(dz_thresholds, "backend.sim.dz_thresholds"));
  if (dz_weights.size() != dz_thresholds.size())
    bad_length("dz_weights", dz_weights.size(), dz_thresholds.size(), " (one per dead-zone threshold)");
  require(detail::check_finite<double>(dz_weights, "backend.sim.dz_weights"));
  if (!(std::isfinite(velocity_filter_s) && velocity_filter_s >= 0))
    bad("velocity_filter_s", velocity_filter_s, "must be finite and >= 0");
  if (!(max_rate_v_per_s > 0))
    bad("max_rate_v_per_s", max_rate_v_per_s, "must be a number > 0 (V/s, the rate law's range; inf: unbounded)");
  if (dynamics) {
    finite_pos("natural_frequency_hz", natural_frequency_hz);
    // (with the Nyquist bound of validate_period this keeps the RK4 sub-steps stable)
    if (!(std::isfinite(damping_ratio) && damping_ratio > 0 && damping_ratio <= 100))
      bad("damping_ratio", damping_ratio, "must be a number in (0, 100]");
  }
  finite_pos("sensor_resolution_um", sensor_resolution_um);
  if (!(std::isfinite(sensor_noise_um) && sensor_noise_um >= 0))
    bad("sensor_noise_um", sensor_noise_um, "must be finite and >= 0");
  if (!std::isfinite(sensor_min_um)) bad("sensor_min_um", sensor_min_um, "must be finite");
  if (!(std::isfinite(sensor_max_um) && sensor_max_um > sensor_min_um))
    bad("sensor_max_um", sensor_max_um, "must be finite and > sensor_min_um");
  if (sensor_delay_samples < 0 || sensor_delay_samples > max_sensor_delay_samples)
    bad("sensor_delay_samples", sensor_delay_samples,
        "must be an integer in [0, " + std::to_string(max_sensor_delay_samples) + "]");
  if (!(std::isfinite(creep.percent_per_decade) && creep.percent_per_decade >= 0 && creep.percent_per_decade <= 10))
    bad("creep.percent_per_decade", creep.percent_per_decade, "must be a finite number in [0, 10] %");
  if (!(std::isfinite(creep.min_time_s) && creep.min_time_s >= 1e-6 && creep.min_time_s <= 1e3))
    bad("creep.min_time_s", creep.min_time_s, "must be a finite number in [1e-06, 1000] s");
  if (!(std::isfinite(creep.max_time_s) && creep.max_time_s >= 10 * creep.min_time_s &&
        creep.max_time_s <= creep.min_time_s * std::pow(10.0, PlantCreepConfig::max_decades)))
    bad("creep.max_time_s", creep.max_time_s, "must be a finite number from 10 to 1e9 times creep.min_time_s");
  if (creep.per_decade < 1 || creep.per_decade > 10)
    bad("creep.per_decade", creep.per_decade, "must be an integer in [1, 10]");
  if (has_model_creep()) {
    const CreepParams<double> k{model_creep_thresholds, model_creep_time_constants, model_creep_weights, 1.0};
    if (Error e = validate_creep(k)) {
      const driver::ConfigError c = driver::ConfigError::from(e);  // "creep.*": the model's field, under the plant's name
      throw c.renamed("backend.sim.model_" + c.field());
    }
    if (creep.enabled)
      bad("creep.enabled", 1.0, "the plant has its model's creep (model_creep_*): give one creep, not both");
  }
  if (!(std::isfinite(sensor_offset_um) && std::fabs(sensor_offset_um) <= 1e9))
    bad("sensor_offset_um", sensor_offset_um, "must be a finite number in [-1e9, 1e9] um");
  if (!(std::isfinite(disturbance.start_s) && disturbance.start_s >= 0))
    bad("disturbance.start_s", disturbance.start_s, "must be finite and >= 0");
  if (!(std::isfinite(disturbance.step_um) && std::fabs(disturbance.step_um) <= 1e3))
    bad("disturbance.step_um", disturbance.step_um, "must be a finite number in [-1000, 1000] um");
  if (!(std::isfinite(fault.start_s) && fault.start_s >= 0)) bad("fault.start_s", fault.start_s, "must be finite and >= 0");
  if (!(std::isfinite(fault.duration_s) && fault.duration_s >= 0))
    bad("fault.duration_s", fault.duration_s, "must be finite and >= 0 (0: until the end)");
  if (!(std::isfinite(fault.period_s) && fault.period_s >= 0)) bad("fault.period_s", fault.period_s, "must be finite and >= 0 (0: once)");
  if (fault.period_s > 0 && !(fault.duration_s > 0 && fault.duration_s < fault.period_s))
    bad("fault.period_s", fault.period_s, "a repeating fault needs 0 < duration_s < period_s");
  if (!(std::isfinite(fault.late_by_s) && fault.late_by_s >= 0))
    bad("fault.late_by_s", fault.late_by_s, "must be finite and >= 0");
}

void SimPlantConfig::validate_period(double period_s) const {
  if (!(std::isfinite(period_s) && period_s > 0)) throw driver::DriverError("sim plant: period must be > 0, got " + text::number_text(period_s));
  const std::size_t kept = reading_history - 1 - static_cast<std::size_t>(sensor_delay_samples);
  if (fault.kind == FaultKind::late_samples && !(fault.late_by_s < static_cast<double>(kept) * period_s))
    bad("fault.late_by_s", fault.late_by_s,
        "must be less than " + std::to_string(kept) + " loop periods (" +
            text::number_text(static_cast<double>(kept) * period_s) + " s; " + std::to_string(reading_history - 1) +
            " minus sensor_delay_samples)");
  // the sampled resonance must be below Nyquist (above it the discrete plant is meaningless
  // and its transition matrix overflows to NaN within the first sample)
  if (dynamics && !(natural_frequency_hz < 0.5 / period_s))
    bad("natural_frequency_hz", natural_frequency_hz,
        "must be below half the loop rate (" + text::number_text(0.5 / period_s) + " Hz at loop.rate_hz = " +
            text::number_text(1.0 / period_s) + ")");
}

RateModelParams<double> SimPlant::actuator_params(double creep_sample_period) const {
  RateModelParams<double> p;
  p.model.play_thresholds = cfg_.play_thresholds;
  p.model.play_weights = cfg_.weight_alpha;
  p.model.dz_thresholds = cfg_.dz_thresholds;
  p.model.dz_weights = cfg_.dz_weights;
  p.model.input_min = cfg_.amplifier_min_v / cfg_.amplifier_gain;  // what the amplifier can apply
  p.model.input_max = cfg_.amplifier_max_v / cfg_.amplifier_gain;
  p.rate_slopes = cfg_.weight_beta;
  p.rate.source = RateSource::external;  // the plant gives the rate of its input (below)
  p.rate.max_rate = cfg_.max_rate_v_per_s;
  if (cfg_.has_model_creep())
    p.creep = {cfg_.model_creep_thresholds, cfg_.model_creep_time_constants, cfg_.model_creep_weights, creep_sample_period};
  return p;
}

SimPlant::SimPlant(SimPlantConfig cfg) : cfg_(std::move(cfg)) {
  cfg_.validate();
  // the creep's coefficients need the period: configure() sets them; this checks the rest
  RateModelParams<double> p = actuator_params(std::numeric_limits<double>::quiet_NaN());
  p.creep = {};
  require(actuator_.configure(p));
}

void SimPlant::configure(double period_s) {
  cfg_.validate_period(period_s);
  period_s_ = period_s;
  if (cfg_.has_model_creep()) require(actuator_.configure(actuator_params(period_s)));
  RateOptions<double> ro;
  ro.source = RateSource::input;
  ro.sample_period = period_s;
  ro.time_constant = cfg_.velocity_filter_s;
  require(rate_.configure(ro));
  {
    std::vector<double> tau, w;
    plant_creep_spectrum(cfg_.creep, tau, w);
    const double r0 = 0.0;
    CreepParams<double> cp;
    if (!tau.empty()) cp = {Span<const double>(&r0, 1), {tau.data(), tau.size()}, {w.data(), w.size()}, period_s};
    require(creep_.configure(cp));
  }
  dac_max_code_ = (1u << cfg_.dac_bits) - 1u;
  if (cfg_.dynamics) {
    // Exact zero-order-hold transition of e'' = -w^2 e - 2 zeta w e' over one period,
    // by RK4 with 2000 sub-steps on the two basis states.
    const double w = kTwoPi * cfg_.natural_frequency_hz, zeta = cfg_.damping_ratio;
    const int sub = 2000;
    const double h = period_s / sub;
    auto f = [&](double e, double de, double& o1, double& o2) {
      o1 = de;
      o2 = -w * w * e - 2 * zeta * w * de;
    };
    for (int col = 0; col < 2; ++col) {
      double e = col == 0 ? 1.0 : 0.0, de = col == 0 ? 0.0 : 1.0;
      for (int i = 0; i < sub; ++i) {
        double k1a, k1b, k2a, k2b, k3a, k3b, k4a, k4b;
        f(e, de, k1a, k1b);
        f(e + h / 2 * k1a, de + h / 2 * k1b, k2a, k2b);
        f(e + h / 2 * k2a, de + h / 2 * k2b, k3a, k3b);
        f(e + h * k3a, de + h * k3b, k4a, k4b);
        e += h / 6 * (k1a + 2 * k2a + 2 * k3a + k4a);
        de += h / 6 * (k1b + 2 * k2b + 2 * k3b + k4b);
      }
      phi_[0][col] = e;
      phi_[1][col] = de;
    }
  }
  configured_ = true;
}

void SimPlant::activate() {
  if (!configured_) throw driver::DriverError("sim plant: activate() before configure()");
  std::uint64_t s = cfg_.seed;
  for (auto& r : rng_) r = splitmix64(s);
  have_spare_ = false;
  actuator_.reset();  // virgin plays
  creep_.relax(0.0);
  z_ = z_dot_ = disturb_um_ = 0.0;
  z_history_.fill(cfg_.sensor_offset_um);
  steps_ = 0;
  stuck_latched_ = false;
  amp_enabled_ = true;
  dac_code_ = code_for(0.0);
  amp_v_ = std::clamp(cfg_.amplifier_gain * dac_voltage(), cfg_.amplifier_min_v, cfg_.amplifier_max_v);
  rate_.reset(amp_v_ / cfg_.amplifier_gain);  // the first period's rate is against the power-up input
  active_ = true;
}

void SimPlant::deactivate() { active_ = false; }

std::uint32_t SimPlant::code_for(double volts) const noexcept {
  const double span = cfg_.dac_max_v - cfg_.dac_min_v;
  const double c = std::nearbyint((volts - cfg_.dac_min_v) / span * static_cast<double>(dac_max_code_));
  if (!(c >= 0.0)) return 0;  // also NaN
  if (c >= static_cast<double>(dac_max_code_)) return dac_max_code_;
  return static_cast<std::uint32_t>(c);
}

double SimPlant::dac_voltage() const noexcept {
  return cfg_.dac_min_v + static_cast<double>(dac_code_) * (cfg_.dac_max_v - cfg_.dac_min_v) /
                              static_cast<double>(dac_max_code_);
}

bool SimPlant::fault_active() const noexcept {
  const FaultInjection& f = cfg_.fault;
  if (f.kind == FaultKind::none) return false;
  const double t = static_cast<double>(steps_) * period_s_;
  // compare in samples to avoid round-off at the boundaries
  const double start = std::ceil(f.start_s / period_s_ - 1e-9);
  const double now = static_cast<double>(steps_);
  if (now < start) return false;
  (void)t;
  if (f.duration_s == 0.0) return true;
  const double len = std::ceil(f.duration_s / period_s_ - 1e-9);
  if (f.period_s == 0.0) return now < start + len;
  const double every = std::ceil(f.period_s / period_s_ - 1e-9);
  return std::fmod(now - start, every) < len;
}

std::uint64_t SimPlant::next_u64() noexcept {  // xoshiro256**
  const std::uint64_t result = rotl(rng_[1] * 5, 7) * 9;
  const std::uint64_t t = rng_[1] << 17;
  rng_[2] ^= rng_[0];
  rng_[3] ^= rng_[1];
  rng_[1] ^= rng_[2];
  rng_[0] ^= rng_[3];
  rng_[2] ^= t;
  rng_[3] = rotl(rng_[3], 45);
  return result;
}

double SimPlant::gaussian() noexcept {  // Box-Muller, deterministic across platforms
  if (have_spare_) {
    have_spare_ = false;
    return spare_;
  }
  double u1 = static_cast<double>(next_u64() >> 11) * 0x1.0p-53;
  const double u2 = static_cast<double>(next_u64() >> 11) * 0x1.0p-53;
  if (u1 < 1e-300) u1 = 1e-300;
  const double rad = std::sqrt(-2.0 * std::log(u1));
  spare_ = rad * std::sin(kTwoPi * u2);
  have_spare_ = true;
  return rad * std::cos(kTwoPi * u2);
}

double SimPlant::advance_actuator() noexcept {
  // Amplifier output held over this period.
  amp_v_ = amp_enabled_ ? std::clamp(cfg_.amplifier_gain * dac_voltage(), cfg_.amplifier_min_v, cfg_.amplifier_max_v)
                        : 0.0;
  const double x = amp_v_ / cfg_.amplifier_gain;
  double zs = actuator_.step(x, rate_.update(x));  // quasi-static displacement
  if (!creep_.empty()) {
    creep_.advance(zs);  // the states after zs held over this period (math.md §8.1)
    zs += creep_.output();
  }
  return zs;
}

void SimPlant::advance_output(double zs) noexcept {
  if (cfg_.dynamics) {
    const double e = z_ - zs;
    const double e1 = phi_[0][0] * e + phi_[0][1] * z_dot_;
    const double de1 = phi_[1][0] * e + phi_[1][1] * z_dot_;
    z_ = zs + e1;
    z_dot_ = de1;
  } else {
    z_ = zs;
  }
  ++steps_;
  const DisturbanceConfig& d = cfg_.disturbance;
  // the step acts from the first period that ends after start_s (compared in samples)
  disturb_um_ = d.enabled && static_cast<double>(steps_) > std::ceil(d.start_s / period_s_ - 1e-9) ? d.step_um : 0.0;
  z_history_[steps_ % history] = cfg_.sensor_offset_um + z_ + disturb_um_;
}

driver::IoStatus SimPlant::read(std::int64_t now_ns, driver::Reading& out) noexcept {
  if (!active_) return driver::IoStatus::not_active;
  advance_output(advance_actuator());
  return sense(now_ns, out);
}

driver::IoStatus SimPlant::sense(std::int64_t now_ns, driver::Reading& out) noexcept {
  const bool faulted = fault_active();
  const FaultKind kind = faulted ? cfg_.fault.kind : FaultKind::none;
  if (kind == FaultKind::driver_error) return driver::IoStatus::error;
  if (kind == FaultKind::sensor_dropout) return driver::IoStatus::no_data;
  const auto delay = static_cast<std::uint64_t>(cfg_.sensor_delay_samples);
  double z = z_history_[(steps_ - std::min<std::uint64_t>(delay, steps_)) % history];
  out.t_ns = now_ns;
  if (kind == FaultKind::late_samples) {
    const auto lag = static_cast<std::uint64_t>(std::llround(cfg_.fault.late_by_s / period_s_));
    z = z_history_[(steps_ - std::min<std::uint64_t>(lag + delay, steps_)) % history];
    out.t_ns = now_ns - static_cast<std::int64_t>(std::llround(cfg_.fault.late_by_s * 1e9));
  }
  // interferometer: noise, then its resolution
  const double res = cfg_.sensor_resolution_um;
  double m = z + (cfg_.sensor_noise_um > 0 ? cfg_.sensor_noise_um * gaussian() : 0.0);
  m = std::nearbyint(m / res) * res;
  // A/D over [sensor_min_um, sensor_max_um]
  const double adc_max = static_cast<double>((1u << cfg_.adc_bits) - 1u);
  const double span = cfg_.sensor_max_um - cfg_.sensor_min_um;
  double code = std::nearbyint((m - cfg_.sensor_min_um) / span * adc_max);
  out.flags = driver::reading_ok;
  if (code <= 0.0) {
    code = 0.0;
    out.flags |= driver::reading_saturated;
  } else if (code >= adc_max) {
    code = adc_max;
    out.flags |= driver::reading_saturated;
  }
  out.position_um = cfg_.sensor_min_um + code * span / adc_max;
  if (kind == FaultKind::nan_reading) out.position_um = std::numeric_limits<double>::quiet_NaN();
  return driver::IoStatus::ok;
}

driver::IoStatus SimPlant::write(const driver::Command& cmd) noexcept {
  if (!active_) return driver::IoStatus::not_active;
  const bool faulted = fault_active();
  const FaultKind kind = faulted ? cfg_.fault.kind : FaultKind::none;
  if (kind == FaultKind::driver_error) return driver::IoStatus::error;
  const std::uint32_t want = code_for(cmd.volts);
  if (kind == FaultKind::stuck_dac) {
    if (!stuck_latched_) {
      stuck_code_ = dac_code_;
      stuck_latched_ = true;
    }
    dac_code_ = stuck_code_;
    return want == stuck_code_ ? driver::IoStatus::ok : driver::IoStatus::readback_mismatch;
  }
  stuck_latched_ = false;
  dac_code_ = want;
  return driver::IoStatus::ok;
}

driver::IoStatus SimPlant::disable_output() noexcept {
  if (!active_) return driver::IoStatus::not_active;
  amp_enabled_ = false;
  amp_v_ = 0.0;
  return driver::IoStatus::ok;
}

std::vector<double> SimPlant::cumulative_weights_at(double v) const {
  std::vector<double> s;
  double acc = 0.0;
  for (std::size_t k = 0; k < cfg_.weight_alpha.size(); ++k) {
    acc += affine_weight(cfg_.weight_alpha[k], cfg_.weight_beta[k], rate_in_law_range(v, cfg_.max_rate_v_per_s));
    s.push_back(acc);
  }
  return s;
}

}  // namespace pihyst::runtime
