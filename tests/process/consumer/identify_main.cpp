// A downstream project using pihyst::identify: fit the Section III-D plant from its own
// noise-free record (plant layout, d' of its inverse dead zone, its ws_0 as normalisation).
#include <cmath>
#include <cstdio>
#include <pihyst/identify/fit.hpp>
#include <pihyst/paper.hpp>

int main() {
  namespace id = pihyst::identify;
  id::Record rec;
  pihyst::PiModel<double> plant;
  if (plant.configure(pihyst::paper::sec3d_model())) return 1;
  const double extrema[] = {10, 0, 10, 0, 7, 2, 9, 1, 5, 3, 8, 0};
  double at = 0;
  rec.x.push_back(0);
  for (double e : extrema) {
    for (int i = 1; i <= 2000; ++i) rec.x.push_back(at + (e - at) * i / 2000.0);
    at = e;
  }
  for (double x : rec.x) rec.z.push_back(plant.step(x));
  id::FitOptions o;
  o.play_thresholds.assign(pihyst::paper::sec3d_thresholds.begin(), pihyst::paper::sec3d_thresholds.end());
  const double ws0 = pihyst::paper::sec3d_dz_weights[0], ws1 = pihyst::paper::sec3d_dz_weights[1];
  o.dz_output_thresholds = {0.0, ws0 * 8.0, ws0 * 12.0 + ws1 * 4.0};
  o.dead_zone_first_weight = ws0;
  id::FittedModel m;
  try {
    m = id::fit_equation_error({rec}, o);
  } catch (const id::FitError& e) {
    std::printf("fit failed: %s\n", e.what());
    return 1;
  }
  std::printf("w0 = %.9f (plant -1.603), rms %.3g um\n", m.play_weights[0], m.report.rms_error);
  return std::fabs(m.play_weights[0] + 1.603) < 1e-6 ? 0 : 1;
}
