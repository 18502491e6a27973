#pragma once
// The numbers `pihyst repro` prints, as JSON: the one spelling of their keys, for the
// tool and the Python module (pihyst.repro).
#include <cstdint>
#include <string>

#include <nlohmann/json.hpp>

#include "pihyst/repro/feedback.hpp"
#include "pihyst/repro/scan_speed.hpp"
#include "pihyst/repro/repro.hpp"
#include "pihyst/repro/table2.hpp"
#include "pihyst/repro/xy.hpp"

namespace pihyst::repro {

// figure: "eq9" (with the inverse parameters) or "fig5" (the round trip only).
nlohmann::json eq9_json(const std::string& figure, const Eq9Result& r);
nlohmann::json fig11_json(const Fig11Result& r);
nlohmann::json nonperiodic_json(std::uint64_t seed, const NonperiodicResult& r);
// docs/feedback.md's table: PID, feed-forward and ILC on the resonant plant.
nlohmann::json feedback_json(std::uint64_t seed, const FeedbackStudy& study);
// The coupled XY stage (pihyst repro xy): rows[] per config and axis, the matrices.
nlohmann::json xy_json(std::uint64_t seed, const XyStudy& study);
// pihyst repro scan-speed: rows as feedback_json's, the plant, the identified dynamics.
nlohmann::json scan_speed_json(std::uint64_t seed, const ScanSpeedStudy& study);
// With the paper's measured Table II beside the simulated rows.
nlohmann::json table2_json(const Table2Options& options, const Table2Result& r);

}  // namespace pihyst::repro
