// The fixed-size float compensator as firmware would use it: configured once from
// constant tables, then one step per control interrupt; and two of them as a coupled XY
// stage (CoupledCompensator). Built for a Cortex-M4F by
// tests/embedded/cortex_m4.sh, which checks that no heap function is linked.
#include <pihyst/compensator.hpp>
#include <pihyst/coupled_compensator.hpp>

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
// An XY stage (math.md §9): two such axes and a 3 % coupling each way.
constexpr float kCoupling[4] = {1.0f, 0.03f, 0.03f, 1.0f};
pihyst::CoupledCompensator<pihyst::Compensator<float, 12, 3>, 2> g_xy;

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

// The XY stage: both axes the table above, decoupled through K.
extern "C" int pihyst_fw_xy_configure() {
  pihyst::AxisConfig<float> axes[2];
  for (pihyst::AxisConfig<float>& a : axes) {
    a.model.model.play_thresholds = {kR, 12};
    a.model.model.play_weights = {kW, 12};
    a.model.model.dz_thresholds = {kD, 3};
    a.model.model.dz_weights = {kWs, 3};
  }
  return static_cast<int>(g_xy.configure(axes, kCoupling).code);
}

// One control period of both axes: desired (x, y) displacement (um) -> two D/A volts.
extern "C" void pihyst_fw_xy_step(const float* z, float* volts) {
  pihyst::StepResult<float> out[2];
  (void)g_xy.step(pihyst::Span<const float>(z, 2), out);
  volts[0] = out[0].x;
  volts[1] = out[1].x;
}

#ifdef PIHYST_FW_MAIN
volatile float g_in = 0, g_out = 0;
volatile float g_xy_in[2] = {0, 0}, g_xy_out[2] = {0, 0};
int main() {
  if (pihyst_fw_configure(1) != 0) return 1;
  if (pihyst_fw_xy_configure() != 0) return 2;
  for (;;) {
    g_out = pihyst_fw_step(g_in, g_in);
    const float z[2] = {g_xy_in[0], g_xy_in[1]};
    float v[2];
    pihyst_fw_xy_step(z, v);
    g_xy_out[0] = v[0];
    g_xy_out[1] = v[1];
  }
}
#endif
