#pragma once
// iio-sim's devices: a 16-bit D/A and a 16-bit A/D with the simulated plant (SimPlant,
// the one ffctl's "sim" backend runs in process) between them. A sample written to the
// D/A is applied and advances the plant one period; the A/D then holds that period's
// reading. Opening the A/D's buffer starts a session (a fresh plant, its first period
// read with the D/A at its start code), as ffcan-sim does when a host connects, so that
// the host's k-th reading answers its (k-1)-th command, as in process.
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>

#include "pihyst/runtime/sim_plant.hpp"

namespace pihyst::iio_sim {

struct Channel16 {
  double v_min = 0.0, v_max = 10.0;  // code 0 ... 65535
  double volts_per_code() const { return (v_max - v_min) / 65535.0; }
  // IIO's attributes: volts = (raw + offset) * scale, scale in mV
  double scale_mv() const { return volts_per_code() * 1e3; }
  double offset_codes() const { return v_min / volts_per_code(); }
};

class PlantDevices {
 public:
  PlantDevices(runtime::SimPlantConfig cfg, double period_s, double sensor_min_um, double sensor_max_um)
      : cfg_(std::move(cfg)), period_s_(period_s), um_min_(sensor_min_um), um_max_(sensor_max_um) {
    dac.v_min = cfg_.dac_min_v;
    dac.v_max = cfg_.dac_max_v;
    adc.v_min = 0.0;  // the sensor's 0 ... 10 V output spans its displacement range
    adc.v_max = 10.0;
  }

  Channel16 dac, adc;

  // The A/D's buffer opened: a new session.
  void start_session() {
    plant_.emplace(cfg_);
    plant_->configure(period_s_);
    plant_->activate();
    dac_code_ = 0;
    produce();
  }
  bool in_session() const { return plant_.has_value(); }
  void end_session() { plant_.reset(); }

  // One D/A sample: apply it and advance the plant one period.
  void write_dac(std::uint16_t code) {
    dac_code_ = code;
    ++dac_samples;
    if (!plant_) return;
    (void)plant_->write(driver::Command{0, dac.v_min + code * dac.volts_per_code()});
    produce();
  }
  // The newest A/D sample and its number (0: none yet).
  std::uint64_t adc_seq() const { return adc_seq_; }
  std::uint16_t adc_code() const { return adc_code_; }
  std::uint16_t dac_code() const { return dac_code_; }

  // The sensor's mapping as an ffctl [backend.iio] states it.
  double um_per_v() const { return (um_max_ - um_min_) / (adc.v_max - adc.v_min); }
  double um_offset() const { return um_min_ - adc.v_min * um_per_v(); }

  std::uint64_t dac_samples = 0, adc_samples = 0, saturated = 0;

 private:
  void produce() {
    driver::Reading r;
    const driver::IoStatus st = plant_->read(0, r);
    double v = adc.v_min;
    if (st == driver::IoStatus::ok && std::isfinite(r.position_um)) v = (r.position_um - um_offset()) / um_per_v();
    double c = std::nearbyint((v - adc.v_min) / adc.volts_per_code());
    if (c < 0 || c > 65535) {
      ++saturated;
      c = c < 0 ? 0 : 65535;
    }
    adc_code_ = static_cast<std::uint16_t>(c);
    ++adc_seq_;
    ++adc_samples;
  }

  runtime::SimPlantConfig cfg_;
  double period_s_;
  double um_min_, um_max_;
  std::optional<runtime::SimPlant> plant_;
  std::uint16_t dac_code_ = 0, adc_code_ = 0;
  std::uint64_t adc_seq_ = 0;
};

}  // namespace pihyst::iio_sim
