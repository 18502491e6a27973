#pragma once
// The simulated stage of many axes (math.md §9.1): each axis its own SimPlant (D/A,
// amplifier, PI actuator with its creep, resonance, disturbance, sensor with its noise and
// faults), and the coupling K between the axes' actuators and their dynamics:
//   g_i = Γ_i(x_i)  (axis i's actuator with creep, SimPlant::advance_actuator)
//   z   = K g       (coupling_matrix.hpp, as CoupledModel)
//   axis i's dynamics, disturbance and sensor then act on z_i.
// So a crosstalk is the stage's geometry (one actuator moves the other axis's sensor
// target), and the resonances filter what each axis's sensor target sees. Plant time
// advances by one period per read_all(), as SimPlant's. write() drives axis 0 alone; read()
// advances every axis (one period of the stage) and returns axis 0's reading.
#include <array>
#include <cstddef>
#include <memory>
#include <vector>

#include "pihyst/coupling_matrix.hpp"
#include "pihyst/runtime/axis_pipeline.hpp"
#include "pihyst/runtime/sim_plant.hpp"

namespace pihyst::runtime {

class CoupledSimPlant final : public driver::IoDriver {
 public:
  static constexpr std::size_t max_axes = max_loop_axes;
  // axes: 1 to max_axes plants (each validated as SimPlant's, errors named
  // "axis[i].backend.sim.*"); coupling: K, A x A row-major, or empty for none (errors
  // named "backend.sim.coupling.matrix").
  CoupledSimPlant(std::vector<SimPlantConfig> axes, std::vector<double> coupling);

  void configure(double period_s) override;
  void activate() override;
  void deactivate() override;
  std::size_t axes() const noexcept override { return n_; }
  void read_all(std::int64_t now_ns, driver::Reading* out, driver::IoStatus* status) noexcept override;
  [[nodiscard]] driver::IoStatus write_all(const driver::Command* cmds) noexcept override;
  driver::OutputRange axis_output_range(std::size_t axis) const noexcept override {
    return plants_[axis]->output_range();
  }
  [[nodiscard]] driver::IoStatus read(std::int64_t now_ns, driver::Reading& out) noexcept override;
  [[nodiscard]] driver::IoStatus write(const driver::Command& cmd) noexcept override { return plants_[0]->write(cmd); }
  [[nodiscard]] driver::IoStatus disable_output() noexcept override;
  driver::OutputRange output_range() const noexcept override { return plants_[0]->output_range(); }
  const char* name() const noexcept override { return "sim"; }

  const SimPlant& axis(std::size_t i) const noexcept { return *plants_[i]; }
  const CouplingMatrix<double, max_axes>& coupling() const noexcept { return k_; }

 private:
  void advance() noexcept;  // one period of every axis, K between actuators and dynamics

  std::array<std::unique_ptr<SimPlant>, max_axes> plants_{};
  std::size_t n_ = 0;
  CouplingMatrix<double, max_axes> k_{};
};

}  // namespace pihyst::runtime
