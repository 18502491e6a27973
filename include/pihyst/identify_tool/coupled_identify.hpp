#pragma once
// Identification of a coupled stage of A axes (math.md §9.6), as `pihyst identify` runs it
// on records with columns t, x0..x{A-1}, z0..z{A-1}: the per-axis hysteresis Γ_i (each by
// identify_model, the one-axis identification) and the coupling K of z = K Γ(x), with the
// convention diag(K) = 1 (K and the scale of Γ_j are not separately identifiable).
// Alternating least squares: w = K⁻¹ z, each axis's Γ_i fitted to (x_i, w_i), then each
// row of K from z_i − ĝ_i = Σ_{j≠i} K_ij ĝ_j (ĝ = the fitted axes' outputs), until K
// settles. Not real-time: allocates and throws (io::InputError for bad records or options,
// std::runtime_error for a failed solve).
#include <cstddef>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "pihyst/identify_tool/identify_model.hpp"

namespace pihyst::identify_tool {

// A record of many axes: one time column (may be empty), each axis's input x[i] (V) and
// reading z[i] (µm), of one length.
struct AxesRecord {
  std::string source;
  std::vector<double> t;
  std::vector<std::vector<double>> x, z;  // [axis][sample]
  std::vector<std::size_t> lines;         // file line of each sample (may be empty)
  std::size_t axes() const { return x.size(); }
};

// The multi-axis record columns of a CSV header: "x0".."x{A-1}" and "z0".."z{A-1}". 0 when
// the header has neither x0 nor z0 (a one-axis record, t,x,z); otherwise A, the highest
// index + 1 of any xN or zN column, and every one of the 2A columns must be there: a missing
// one is refused naming it (InputError, field the column, e.g. "z1").
std::size_t record_axes(const std::vector<std::string>& header, const std::string& source);

// Axis i's model name: "axis<i>", or "<name>-axis<i>" with --name.
std::string axis_name(const std::string& name, std::size_t axis);

struct CoupledIdentified {
  std::vector<IdentifiedModel> axes;  // axis i's model, fitted on (x_i, w_i), w = K⁻¹ z
  std::vector<double> coupling;       // K, a x a row-major, diag(K) = 1
  double condition_number = 1;        // K's, 2-norm (coupling_matrix.hpp)
  std::size_t iterations = 0;         // alternations run
  double last_change = 0;             // max |ΔK_ij| of the last alternation
  // per axis, the coupled model z_i = Σ_j K_ij ĝ_j against the records' z_i (µm), over
  // each record's fitted samples (from its fit_from on)
  std::vector<double> rms_error, max_error;
  std::vector<std::string> warnings;  // the coupling's own (each axis's are in axes[i].warnings)
};

inline constexpr std::size_t max_coupling_axes = 4;  // as ffctl's [[axis]] tables
inline constexpr std::size_t max_coupling_iterations = 40;
inline constexpr double coupling_tolerance = 1e-9;  // max |ΔK_ij| that ends the alternation

// Refuses: no records, records of different axis counts, fewer than 2 axes, an axis whose
// input never moves over all records ("x{j}": K is not identifiable), columns of different
// lengths; each axis's record as identify_record checks it. `data` names the records.
CoupledIdentified identify_coupled(const std::vector<AxesRecord>& records, const IdentifySettings& s,
                                   const std::string& data);

// What `pihyst identify` prints for a coupled fit: axes[] (each axis's identify_json and its
// coupled rms_error/max_error), coupling_matrix, coupling_condition_number,
// coupling_iterations, rms_error/max_error (the worst axis's).
nlohmann::json coupled_identify_json(const CoupledIdentified& m, const IdentifySettings& s, std::size_t records);

}  // namespace pihyst::identify_tool
