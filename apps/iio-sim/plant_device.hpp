#pragma once
// iio-sim's devices: a 16-bit D/A and a 16-bit A/D of one channel per axis, with each
// axis's simulated plant (SimPlant, the one ffctl's "sim" backend runs in process) between
// its channels. A sample written to the
// D/A is applied and advances the plant one period; the A/D then holds that period's
// reading. Opening the A/D's buffer starts a session (a fresh plant, its first period
// read with the D/A at its start code), as ffcan-sim does when a host connects, so that
// the host's k-th reading answers its (k-1)-th command, as in process.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "pihyst/runtime/sim_plant.hpp"

namespace pihyst::iio_sim {

struct Channel16 {
  double v_min = 0.0, v_max = 10.0;  // code 0 ... 65535
  double volts_per_code() const { return (v_max - v_min) / 65535.0; }
  // IIO's attributes: volts = (raw + offset) * scale, scale in mV
  double scale_mv() const { return volts_per_code() * 1e3; }
  double offset_codes() const { return v_min / volts_per_code(); }
};

// One axis's plant configuration and its sensor's displacement range (the A/D's 0 ... 10 V).
struct PlantAxis {
  runtime::SimPlantConfig sim;
  double sensor_min_um = -5.0, sensor_max_um = 25.0;
};

// A axes: D/A channel a drives plant a, whose sensor A/D channel a reads. One D/A sample
// (every axis's code at once) advances every plant one period.
class PlantDevices {
 public:
  PlantDevices(std::vector<PlantAxis> axes, double period_s) : axes_(std::move(axes)), period_s_(period_s) {
    for (const PlantAxis& a : axes_) {
      Channel16 d;
      d.v_min = a.sim.dac_min_v;
      d.v_max = a.sim.dac_max_v;
      dac.push_back(d);
      adc.push_back(Channel16{0.0, 10.0});  // the sensor's 0 ... 10 V output spans its displacement range
    }
    dac_code_.assign(axes_.size(), 0);
    adc_code_.assign(axes_.size(), 0);
  }
  std::size_t axes() const { return axes_.size(); }

  std::vector<Channel16> dac, adc;

  // The A/D's buffer opened: a new session (fresh plants, the D/A at code 0).
  void start_session() {
    plants_.clear();
    for (const PlantAxis& a : axes_) {
      plants_.push_back(std::make_unique<runtime::SimPlant>(a.sim));
      plants_.back()->configure(period_s_);
      plants_.back()->activate();
    }
    std::fill(dac_code_.begin(), dac_code_.end(), 0);
    produce();
  }
  bool in_session() const { return !plants_.empty(); }
  void end_session() { plants_.clear(); }

  // One D/A sample: codes[k] for the k-th axis of `enabled` (the host's buffer holds the
  // channels it enabled, in index order); the others hold their code. Every plant advances.
  void write_dac(const std::vector<std::size_t>& enabled, const std::uint16_t* codes) {
    for (std::size_t k = 0; k < enabled.size(); ++k) dac_code_[enabled[k]] = codes[k];
    ++dac_samples;
    if (plants_.empty()) return;
    for (std::size_t a = 0; a < plants_.size(); ++a)
      (void)plants_[a]->write(driver::Command{0, dac[a].v_min + dac_code_[a] * dac[a].volts_per_code()});
    produce();
  }
  // The newest A/D sample's number (0: none yet) and each axis's code in it.
  std::uint64_t adc_seq() const { return adc_seq_; }
  std::uint16_t adc_code(std::size_t a) const { return adc_code_[a]; }
  std::uint16_t dac_code(std::size_t a) const { return dac_code_[a]; }

  // An axis's sensor mapping as an ffctl [backend.iio] states it.
  double um_per_v(std::size_t a) const {
    return (axes_[a].sensor_max_um - axes_[a].sensor_min_um) / (adc[a].v_max - adc[a].v_min);
  }
  double um_offset(std::size_t a) const { return axes_[a].sensor_min_um - adc[a].v_min * um_per_v(a); }

  std::uint64_t dac_samples = 0, adc_samples = 0, saturated = 0;

 private:
  void produce() {
    for (std::size_t a = 0; a < plants_.size(); ++a) {
      driver::Reading r;
      const driver::IoStatus st = plants_[a]->read(0, r);
      double v = adc[a].v_min;
      if (st == driver::IoStatus::ok && std::isfinite(r.position_um)) v = (r.position_um - um_offset(a)) / um_per_v(a);
      double c = std::nearbyint((v - adc[a].v_min) / adc[a].volts_per_code());
      if (c < 0 || c > 65535) {
        ++saturated;
        c = c < 0 ? 0 : 65535;
      }
      adc_code_[a] = static_cast<std::uint16_t>(c);
    }
    ++adc_seq_;
    ++adc_samples;
  }

  std::vector<PlantAxis> axes_;
  double period_s_;
  std::vector<std::unique_ptr<runtime::SimPlant>> plants_;
  std::vector<std::uint16_t> dac_code_, adc_code_;
  std::uint64_t adc_seq_ = 0;
};

}  // namespace pihyst::iio_sim
