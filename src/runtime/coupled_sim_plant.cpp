#include "pihyst/runtime/coupled_sim_plant.hpp"

#include <string>
#include <utility>

#include "pihyst/driver/config_error.hpp"

namespace pihyst::runtime {

CoupledSimPlant::CoupledSimPlant(std::vector<SimPlantConfig> axes, std::vector<double> coupling) {
  const std::size_t n = axes.size();
  if (n < 1 || n > max_axes)
    throw driver::ConfigError("axes", static_cast<double>(n),
                              "the simulated stage has 1 to " + std::to_string(max_axes) + " axes");
  for (std::size_t i = 0; i < n; ++i) {
    try {
      plants_[i] = std::make_unique<SimPlant>(std::move(axes[i]));
    } catch (const driver::ConfigError& e) {
      throw e.renamed("axis[" + std::to_string(i) + "]." + e.field());
    }
  }
  if (Error e = k_.configure(Span<const double>(coupling.data(), coupling.size()), n)) {
    const driver::ConfigError c = driver::ConfigError::from(e);
    throw c.renamed("backend.sim." + c.field());
  }
  n_ = n;
}

void CoupledSimPlant::configure(double period_s) {
  for (std::size_t i = 0; i < n_; ++i) {
    try {
      plants_[i]->configure(period_s);
    } catch (const driver::ConfigError& e) {
      throw e.renamed("axis[" + std::to_string(i) + "]." + e.field());
    }
  }
}

void CoupledSimPlant::activate() {
  for (std::size_t i = 0; i < n_; ++i) plants_[i]->activate();
}

void CoupledSimPlant::deactivate() {
  for (std::size_t i = 0; i < n_; ++i) plants_[i]->deactivate();
}

void CoupledSimPlant::advance() noexcept {
  std::array<double, max_axes> g{}, z{};
  for (std::size_t i = 0; i < n_; ++i) g[i] = plants_[i]->advance_actuator();
  k_.apply(g.data(), z.data());  // z = K g (math.md §9.1)
  for (std::size_t i = 0; i < n_; ++i) plants_[i]->advance_output(z[i]);
}

void CoupledSimPlant::read_all(std::int64_t now_ns, driver::Reading* out, driver::IoStatus* status) noexcept {
  for (std::size_t i = 0; i < n_; ++i)
    if (!plants_[i]->active()) {
      for (std::size_t j = 0; j < n_; ++j) status[j] = driver::IoStatus::not_active;
      return;
    }
  advance();
  for (std::size_t i = 0; i < n_; ++i) status[i] = plants_[i]->sense(now_ns, out[i]);
}

driver::IoStatus CoupledSimPlant::read(std::int64_t now_ns, driver::Reading& out) noexcept {
  std::array<driver::Reading, max_axes> r{};
  std::array<driver::IoStatus, max_axes> s{};
  read_all(now_ns, r.data(), s.data());
  out = r[0];
  return s[0];
}

driver::IoStatus CoupledSimPlant::write_all(const driver::Command* cmds) noexcept {
  driver::IoStatus worst = driver::IoStatus::ok;
  for (std::size_t i = 0; i < n_; ++i) {
    const driver::IoStatus s = plants_[i]->write(cmds[i]);
    if (s != driver::IoStatus::ok && worst == driver::IoStatus::ok) worst = s;
  }
  return worst;
}

driver::IoStatus CoupledSimPlant::disable_output() noexcept {
  driver::IoStatus worst = driver::IoStatus::ok;
  for (std::size_t i = 0; i < n_; ++i) {
    const driver::IoStatus s = plants_[i]->disable_output();
    if (s != driver::IoStatus::ok && worst == driver::IoStatus::ok) worst = s;
  }
  return worst;
}

}  // namespace pihyst::runtime
