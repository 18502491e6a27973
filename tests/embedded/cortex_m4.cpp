// The fixed-size float compensator as firmware would use it: configured once from
// constant tables, then one step per control interrupt. Built for a Cortex-M4F by
// tests/embedded/cortex_m4.sh, which checks that no heap function is linked.
#include <pihyst/compensator.hpp>

namespace {

constexpr float kR[12] = {0, 0.05f, 0.1f, 0.2f, 0.4f, 0.8f, 1.2f, 1.6f, 2.4f, 3.2f, 4, 5};
constexpr float kW[12] = {-1.6030f, 2.1478f, 4.3923f, -3.2764f, 0.7664f, 0.1845f,
                          0.2283f,  0.3222f, 0.3515f, 0.2176f,  0.1358f, -0.3989f};
constexpr float kD[3] = {0, 8, 12};
constexpr float kWs[3] = {0.48538f, -0.02548f, -0.01384f};
// Creep (math.md §8): 3 thresholds x 4 time constants, tau averaged, at a 10 kHz loop.
constexpr float kCreepR[3] = {0, 1, 2.5f};
constexpr float kCreepTau[4] = {1e-3f, 1e-2f, 0.1f, 1};
constexpr float kCreepU[3] = {0.05f, 0.02f, 0.01f};

pihyst::Compensator<float, 12, 3> g_comp;

}  // namespace

// Returns 0 when configured; the error code otherwise.
extern "C" int pihyst_fw_configure(int method) {
  pihyst::RateModelParams<float> rp;
  pihyst::ModelParams<float>& p = rp.model;
  p.play_thresholds = {kR, 12};
  p.play_weights = {kW, 12};
  p.dz_thresholds = {kD, 3};
  p.dz_weights = {kWs, 3};
  rp.creep = {{kCreepR, 3}, {kCreepTau, 4}, {kCreepU, 3}, 1e-4f};
  pihyst::CompensatorOptions<float> opt;
  opt.method = static_cast<pihyst::Method>(method);
  return static_cast<int>(g_comp.configure(rp, opt).code);
}

// One control period: desired displacement (um) and next extremum -> D/A volts.
extern "C" float pihyst_fw_step(float z, float z_next_extremum) {
  return g_comp.step({z, z_next_extremum, true}).x;
}

#ifdef PIHYST_FW_MAIN
volatile float g_in = 0, g_out = 0;
int main() {
  if (pihyst_fw_configure(1) != 0) return 1;
  for (;;) g_out = pihyst_fw_step(g_in, g_in);
}
#endif
