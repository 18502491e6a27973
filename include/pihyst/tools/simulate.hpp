#pragma once
// Running a model forward on a whole input record (pihyst simulate, the Python
// module's Model.simulate): z = Gamma[x] from the model's initial state, with its rate
// law when it has one (rate_model.hpp, math.md §5).
#include <cmath>
#include <cstddef>
#include <limits>
#include <string>
#include <vector>

#include "pihyst/io/model_file.hpp"

namespace pihyst::tools {

// Every output value a tool writes must be finite with a finite square (the error
// statistics square it): else the run stops, naming the sample, rather than write it.
inline bool output_fits(double v) noexcept { return std::isfinite(v) && std::isfinite(v * v); }

// z for x[0..n). An input outside [input.min, input.max] is refused with an InputError
// naming `source`, the line (from `lines`, if given; else the sample) and the value
// (field() "x", index() the sample, value() the input). A model with creep needs the
// input's sample period (s); its creep starts at rest at x[0].
std::vector<double> simulate_model(const io::ModelFile& model, const double* x, std::size_t n, const std::string& source,
                                   const std::vector<std::size_t>& lines = {},
                                   double sample_period = std::numeric_limits<double>::quiet_NaN());

}  // namespace pihyst::tools
