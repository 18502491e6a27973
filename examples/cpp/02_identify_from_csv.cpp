// 02: identification from a record CSV (t,x,z: s, V, um) with pihyst::identify, and the
// model file it gives, as `pihyst identify` writes it.
//   02_identify_from_csv [REC.csv [MODEL.toml]]
// Without a record it writes one first: a known plant (the paper's Section III-D model)
// driven through triangles, so the fit can be checked against the truth.
#include <cmath>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include <pihyst/identify/fit.hpp>
#include <pihyst/io/atomic_file.hpp>
#include <pihyst/io/csv.hpp>
#include <pihyst/io/model_file.hpp>
#include <pihyst/paper.hpp>
#include <pihyst/pihyst.hpp>

int main(int argc, char** argv) {
  namespace id = pihyst::identify;
  const std::string csv = argc > 1 ? argv[1] : "02_record.csv";
  const std::string out = argc > 2 ? argv[2] : "02_model.toml";
  try {
    if (argc <= 1) {  // a record of a known plant
      pihyst::PiModel<double> plant;
      if (plant.configure(pihyst::paper::sec3d_model())) return 1;
      std::vector<double> t, x, z;
      const int extrema_mv[] = {10000, 0, 10000, 2000, 8000, 0, 10000};  // 1 mV a sample
      int mv = 0;
      for (int e : extrema_mv)
        for (; mv != e; mv += e > mv ? 1 : -1) {
          t.push_back(static_cast<double>(t.size()) * 1e-4);
          x.push_back(mv * 1e-3);
          z.push_back(plant.step(mv * 1e-3));
        }
      pihyst::io::write_csv(csv, {"t", "x", "z"}, {&t, &x, &z});
    }
    const pihyst::io::CsvTable table = pihyst::io::read_csv(csv, {"t", "x", "z"});
    id::Record rec;
    rec.source = csv;
    rec.t = table.column("t");
    rec.x = table.column("x");
    rec.z = table.column("z");
    rec.lines = table.lines;

    id::FitOptions o;  // the paper's layout; the dead zone's d' from eq (9) of d = [0, 8, 12]
    o.play_thresholds = {0, 0.05, 0.1, 0.2, 0.4, 0.8, 1.2, 1.6, 2.4, 3.2, 4, 5};
    o.dz_output_thresholds = {0, 3.88304, 5.72264};
    o.dead_zone_first_weight = 0.48538;
    const id::FittedModel m = id::fit(id::FitMethod::equation_error, {rec}, o);
    std::printf("02_identify_from_csv: %zu samples, rms error %.2e um, sign pattern %s\n", m.report.samples,
                m.report.rms_error, m.report.sign_pattern.c_str());

    pihyst::io::ModelFile mf;
    static_cast<pihyst::OwnedModel<double>&>(mf) = m;
    mf.name = "identified";
    pihyst::io::write_file_atomically(out, pihyst::io::to_toml(mf));
    std::printf("02_identify_from_csv: wrote %s\n", out.c_str());
    return m.report.rms_error < 1e-6 ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "02_identify_from_csv: %s\n", e.what());
    return 1;
  }
}
