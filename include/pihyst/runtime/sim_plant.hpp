#pragma once
// Simulated plant of the Section IV experiment (math.md §6), the default I/O backend:
//   16-bit D/A (0-10 V) -> amplifier (x10, range-limited) -> rate-dependent PI +
//   dead-zone actuator -> optional logarithmic creep -> optional second-order dynamics -> optional load disturbance (an
//   additive displacement step) -> optional sensor delay (whole periods) -> interferometer
//   (resolution, Gaussian noise) -> 16-bit A/D. Each option is off by default.
// Plant time advances by one period per read(), never by the wall clock, so a run is
// deterministic for a seed whatever the loop's latency. Faults can be injected.
//
// Rate dependence (math.md §5): the play weights follow w_k(v) = alpha_k + beta_k v,
// v = |dx/dt| of the actuator input in D/A volts per second (amplifier output / gain),
// low-pass filtered, and within the law's range max_rate_v_per_s (math.md §5.7, saturating
// beyond it). The shipped defaults are the Section III-D plant at
// v = 160 V/s (a full-range 8 Hz triangle: S_0 = -1.603, ill-conditioned); only the
// first two weights depend on v, so S_0(v) = 0.4 - 0.01251875 v and every other S_k is
// the paper's: at 20 V/s (1 Hz) S_0 = 0.1496 > 0, well-conditioned.
#include <array>
#include <cstdint>
#include <limits>
#include <string>
#include <vector>

#include "pihyst/creep.hpp"
#include "pihyst/rate_estimator.hpp"
#include "pihyst/rate_model.hpp"
#include "pihyst/driver/config_error.hpp"
#include "pihyst/driver/driver.hpp"

namespace pihyst::runtime {

enum class FaultKind : std::uint8_t {
  none,
  sensor_dropout,  // read() returns no_data
  nan_reading,     // read() returns a NaN position
  stuck_dac,       // the D/A keeps its code; write() reports readback_mismatch
  late_samples,    // readings arrive late_by_s old
  driver_error,    // read() and write() return error
};

const char* fault_kind_name(FaultKind k) noexcept;

struct SimPlantConfig;
driver::OutputRange effective_output_range(const SimPlantConfig& c) noexcept;

struct FaultInjection {
  FaultKind kind = FaultKind::none;
  double start_s = 0.0;     // plant time after activate()
  double duration_s = 0.0;  // 0: until the end
  double period_s = 0.0;    // > 0: the window [start, start + duration) repeats every period
  double late_by_s = 0.0;   // late_samples: age of the readings (< 64 periods)
};

// A load disturbance: an additive displacement step at a given plant time (after the
// actuator and its dynamics, before the sensor).
struct DisturbanceConfig {
  bool enabled = false;
  double start_s = 0.0;  // plant time after activate()
  double step_um = 0.0;  // added to the true displacement from start_s on
};

// Logarithmic creep of the actuator's displacement (math.md §8.6): after a displacement
// step D the creep adds about D (percent_per_decade / 100) log10(t / min_time_s) for
// min_time_s <= t <= max_time_s, realised as first-order creep operators (r = 0) with
// per_decade time constants per decade and equal weights.
struct PlantCreepConfig {
  bool enabled = false;
  double percent_per_decade = 1.0;  // % of a step per decade of time, in [0, 10]
  double min_time_s = 1e-3;         // the log law's band
  double max_time_s = 1e3;
  int per_decade = 4;               // time constants per decade, in [1, 10]
  static constexpr double max_decades = 9.0;
};

// The spectrum of a PlantCreepConfig: tau_i = e^gamma min_time_s 10^(i/m), i = 0..m d
// (d decades, m per decade, gamma Euler's constant), weights a/m with half weight at the
// two ends, a = percent_per_decade / 100 (math.md §8.6).
void plant_creep_spectrum(const PlantCreepConfig& c, std::vector<double>& time_constants, std::vector<double>& weights);

struct SimPlantConfig {
  std::uint64_t seed = 1;
  // D/A
  int dac_bits = 16;
  double dac_min_v = 0.0;
  double dac_max_v = 10.0;
  // amplifier
  double amplifier_gain = 10.0;
  double amplifier_min_v = 0.0;
  double amplifier_max_v = 100.0;
  // rate-dependent PI + dead zone (input in D/A volts = amplifier output / gain)
  std::vector<double> play_thresholds;  // empty: the defaults below
  std::vector<double> weight_alpha;
  std::vector<double> weight_beta;      // per V/s
  std::vector<double> dz_thresholds;
  std::vector<double> dz_weights;
  double velocity_filter_s = 0.002;     // first-order low-pass of |dx/dt|
  // The rate law's range (math.md §5.7): beyond it the weights saturate at those of this
  // rate, so the plant stays physical however fast it is driven. Infinity (the default, as
  // the plant was recorded with): unbounded.
  double max_rate_v_per_s = std::numeric_limits<double>::infinity();
  // The actuator's own creep operator K[x] on its input (math.md §8.3: z = S[H[x] + K[x]],
  // as a model file's [creep]; weights n_r or n_r n_tau); all empty: none. Unlike `creep`
  // below (a log law on the displacement) it is the identified model's creep, so a plant
  // made from a model file (plant_from_model.hpp) is that model.
  std::vector<double> model_creep_thresholds, model_creep_time_constants, model_creep_weights;
  // optional second-order dynamics
  bool dynamics = false;
  double natural_frequency_hz = 3000.0;
  double damping_ratio = 0.3;
  // interferometer and A/D
  double sensor_resolution_um = 0.08;
  double sensor_noise_um = 0.02;        // standard deviation, before quantisation
  int adc_bits = 16;
  double sensor_min_um = -5.0;          // A/D range mapped to displacement
  double sensor_max_um = 25.0;
  // The sensor's reading where the actuator's displacement is 0 (a model file's [output]
  // offset): readings and true_position_um() are offset + displacement.
  double sensor_offset_um = 0.0;
  // Readings report the displacement this many periods old (a sensor's pipeline delay);
  // 0: the displacement after the period just ended.
  int sensor_delay_samples = 0;
  PlantCreepConfig creep{};
  DisturbanceConfig disturbance{};
  FaultInjection fault{};

  // The shipped defaults (see the header comment).
  static SimPlantConfig defaults();
  bool has_model_creep() const noexcept {
    return !model_creep_thresholds.empty() || !model_creep_time_constants.empty() || !model_creep_weights.empty();
  }
  // Throws ConfigError (config_error.hpp) naming the field ("backend.sim.*") and the value.
  void validate() const;
  // What depends on the loop period: the resonance below Nyquist, late_by_s within the
  // reading history. configure() calls it; a configuration loader may call it first.
  void validate_period(double period_s) const;
  static constexpr std::size_t reading_history = 64;  // periods of readings kept (late_samples)
  static constexpr int max_sensor_delay_samples = 8;
};

class SimPlant final : public driver::IoDriver {
 public:
  explicit SimPlant(SimPlantConfig cfg);

  void configure(double period_s) override;
  void activate() override;
  void deactivate() override;

  [[nodiscard]] driver::IoStatus read(std::int64_t now_ns, driver::Reading& out) noexcept override;
  [[nodiscard]] driver::IoStatus write(const driver::Command& cmd) noexcept override;
  [[nodiscard]] driver::IoStatus disable_output() noexcept override;
  // The D/A range that the amplifier passes unclipped: [dac_min, dac_max] within
  // [amplifier_min_v, amplifier_max_v] / amplifier_gain.
  driver::OutputRange output_range() const noexcept override { return effective_output_range(cfg_); }
  const char* name() const noexcept override { return "sim"; }

  // One period in its parts, for a coupled stage (coupled_sim_plant.hpp), which puts K
  // between them: advance_actuator() steps the amplifier and the actuator with its creep
  // (the axis's Γ(x)); advance_output(z) takes z as that period's quasi-static
  // displacement through the dynamics, the disturbance and the sensor's history; sense()
  // is the reading. read() is the three in a row. Active plants only.
  double advance_actuator() noexcept;
  void advance_output(double zs) noexcept;
  [[nodiscard]] driver::IoStatus sense(std::int64_t now_ns, driver::Reading& out) noexcept;
  bool active() const noexcept { return active_; }

  // Inspection (tests, tools).
  const SimPlantConfig& config() const noexcept { return cfg_; }
  std::uint32_t dac_code() const noexcept { return dac_code_; }
  double dac_voltage() const noexcept;       // what the D/A outputs now
  double amplifier_output_v() const noexcept { return amp_v_; }
  bool amplifier_enabled() const noexcept { return amp_enabled_; }
  // before the sensor (and its delay), in the sensor's coordinates (sensor_offset_um)
  double true_position_um() const noexcept { return cfg_.sensor_offset_um + z_ + disturb_um_; }
  double filtered_velocity() const noexcept { return rate_.rate(); }
  std::uint64_t steps() const noexcept { return steps_; }
  // Cumulative weight sums S_k of the plant at input velocity v (V/s; beyond max_rate_v_per_s, at it).
  std::vector<double> cumulative_weights_at(double v) const;
  // The D/A code a voltage is written as (round to nearest, clamped).
  std::uint32_t code_for(double volts) const noexcept;

 private:
  bool fault_active() const noexcept;
  RateModelParams<double> actuator_params(double creep_sample_period) const;
  double gaussian() noexcept;
  std::uint64_t next_u64() noexcept;

  static constexpr std::size_t history = SimPlantConfig::reading_history;
  SimPlantConfig cfg_;
  double period_s_ = 1e-4;
  bool configured_ = false;
  bool active_ = false;
  std::uint32_t dac_max_code_ = 65535;
  std::uint32_t dac_code_ = 0;
  std::uint32_t stuck_code_ = 0;
  bool stuck_latched_ = false;
  bool amp_enabled_ = true;
  double amp_v_ = 0.0;
  // The actuator: math.md §5's rate-dependent model on the filtered |dx/dt| of its input.
  RateDependentPiModel<double> actuator_;
  RateEstimator<double> rate_;
  // The creep of the quasi-static displacement: its states follow it (r = 0).
  CreepBank<double> creep_;
  double z_ = 0.0, z_dot_ = 0.0;
  double disturb_um_ = 0.0;  // the load disturbance acting now
  double phi_[2][2] = {{1, 0}, {0, 1}};  // dynamics: ZOH transition over one period
  std::array<double, history> z_history_{};
  std::uint64_t steps_ = 0;
  std::array<std::uint64_t, 4> rng_{};
  bool have_spare_ = false;
  double spare_ = 0.0;
};

}  // namespace pihyst::runtime
