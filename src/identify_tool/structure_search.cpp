// identify --auto: the greedy structure search of structure_search.hpp.
#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <thread>

#include "pihyst/identify/creep_holds.hpp"
#include "pihyst/identify_tool/identify_model.hpp"
#include "pihyst/io/input_error.hpp"
#include "pihyst/text/number_text.hpp"
#include "pihyst/text/sample_period.hpp"

namespace pihyst::identify_tool {
namespace {

namespace id = pihyst::identify;

std::string structure_text(const StructureCandidate& c) {
  std::string s = std::to_string(c.plays) + " plays, " + std::to_string(c.dead_zones) + " dead zones, " + c.layout;
  s += c.creep == 0 ? ", no creep" : ", creep " + std::to_string(c.creep) + " (" + c.creep_source + ")";
  return s;
}

// The records with their held-out blocks marked (the fit leaves them out), and the blocks.
struct Split {
  std::vector<id::Record> train;
  std::vector<std::vector<std::pair<std::size_t, std::size_t>>> blocks;
  std::size_t train_samples = 0, validation_samples = 0;
};

Split split_records(const std::vector<id::Record>& raw) {
  Split sp;
  for (const id::Record& r : raw) {
    id::Record t = r;
    t.held_out.assign(r.x.size(), 0);
    sp.blocks.push_back(holdout_blocks(r.x.size()));
    for (const auto& [from, to] : sp.blocks.back()) {
      for (std::size_t i = from; i < to; ++i) t.held_out[i] = 1;
      sp.validation_samples += to - from;
    }
    sp.train_samples += r.x.size();
    sp.train.push_back(std::move(t));
  }
  sp.train_samples -= sp.validation_samples;
  return sp;
}

// Whether every record has a uniform time column (creep needs one) and whether they hold
// the input anywhere (the holds' creep source needs that).
struct CreepData {
  bool uniform = true, holds = false;
};

CreepData creep_data(const std::vector<id::Record>& recs, const IdentifySettings& o) {
  CreepData d;
  std::vector<double> periods;
  double lo = HUGE_VAL, hi = -HUGE_VAL;
  for (const id::Record& r : recs) {
    if (r.t.size() != r.x.size() || r.t.size() < 2 || !text::uniform_period(r.t).uniform()) {
      d.uniform = false;
      return d;
    }
    periods.push_back(text::uniform_period(r.t).period);
    for (double x : r.x) lo = std::min(lo, x), hi = std::max(hi, x);
  }
  id::CreepFitOptions c;
  c.hold_settle_s = o.creep_hold_settle;
  c.hold_tolerance = 1e-6 * ((std::isnan(o.input_max) ? hi : o.input_max) - (std::isnan(o.input_min) ? lo : o.input_min));
  id::detail::for_each_hold(recs, periods, c, [&](std::size_t, std::size_t, std::size_t) { d.holds = true; });
  return d;
}

IdentifySettings candidate_settings(const IdentifySettings& o, const StructureCandidate& c) {
  IdentifySettings s = o;
  s.auto_structure = false;
  s.no_hold_check = true;
  s.plays = c.plays;
  s.plays_given = true;
  s.dead_zones = c.dead_zones;
  s.dead_zones_given = true;
  s.layout = c.layout;
  s.creep = c.creep;
  s.creep_source = c.creep > 0 ? c.creep_source : "joint";
  return s;
}

// Why a fitted model, which a compensator configures (identify_model makes sure of that:
// ill-conditioned weights the singularity-free one takes count as usable), is still not
// one to hand out.
std::string unusable_reason(const IdentifiedModel& m) {
  const id::FittedModel& f = m.fit;
  if (f.has_creep()) {
    double h = 0, c = 0;
    for (double w : f.play_weights) h += w;
    for (double w : f.creep_weights) c += w;
    if (!(std::fabs(c) <= max_creep_share * std::fabs(h)))
      return "the creep's long-time gain " + text::number_text(c) + " exceeds " + text::number_text(max_creep_share) +
             " x the plays' " + text::number_text(h) + ": the creep has swallowed the hysteresis";
  }
  return "";
}

// rms of the model's error over the held-out samples (after each record's start-up), the
// whole record run from its start.
double validation_rms(const IdentifiedModel& m, const std::vector<id::Record>& train) {
  double se = 0;
  std::size_t n = 0;
  for (std::size_t r = 0; r < train.size(); ++r) {
    id::Record rec = train[r];
    for (double& z : rec.z) z -= m.z_offset;
    const std::vector<double> zp = id::predict(m.fit, rec);
    const std::size_t from = r < m.starts.size() ? m.starts[r].fit_from : 0;
    for (std::size_t i = from; i < zp.size(); ++i) {
      if (!rec.held_out[i]) continue;
      const double e = zp[i] - rec.z[i];
      se += e * e;
      ++n;
    }
  }
  return std::sqrt(se / static_cast<double>(std::max<std::size_t>(n, 1)));
}

// The parameters the data chooses freely: the play weights, the dead-zone weights less the
// normalisation, and the creep weights, of which the holds' source (math.md §8.5) fits one
// spectrum over the time constants only (the creep in proportion to the plays).
std::size_t free_parameters(const id::FittedModel& f) {
  std::size_t p = f.play_weights.size() + (f.dz_weights.empty() ? 0 : f.dz_weights.size() - 1);
  if (f.has_creep()) p += f.report.creep_source == "holds" ? f.creep_time_constants.size() : f.creep_weights.size();
  return p;
}

// Replaces `cur`: a usable one beats an unusable one; of two usable ones the one with fewer
// parameters is kept unless the other validates simpler_margin better (equal counts: the
// better validation).
bool better(const StructureCandidate& c, const StructureCandidate& cur) {
  if (c.usable != cur.usable) return c.usable;
  if (!std::isfinite(c.validation_rms_um)) return false;
  if (!std::isfinite(cur.validation_rms_um)) return true;
  if (c.parameters > cur.parameters) return c.validation_rms_um < (1.0 - simpler_margin) * cur.validation_rms_um;
  if (c.parameters < cur.parameters) return !(cur.validation_rms_um < (1.0 - simpler_margin) * c.validation_rms_um);
  return c.validation_rms_um < cur.validation_rms_um;
}

}  // namespace

IdentifiedModel identify_auto(const std::vector<identify::Record>& raw, const IdentifySettings& o, const std::string& data,
                              const std::string& model_source) {
  Split sp = split_records(raw);
  if (sp.train_samples < min_train_samples || sp.validation_samples < min_validation_samples)
    throw io::InputError("identify --auto (" + data + "): the records have " + std::to_string(sp.train_samples + sp.validation_samples) +
                             " samples; holding out " + std::to_string(holdout_blocks_held) + " blocks of 1/" +
                             std::to_string(holdout_block_count) + " of each for validation leaves " +
                             std::to_string(sp.train_samples) + " to fit and " +
                             std::to_string(sp.validation_samples) + " to validate (--auto needs at least " +
                             std::to_string(min_train_samples) + " and " + std::to_string(min_validation_samples) +
                             "); give longer records, or choose the structure (--plays, --dead-zones)",
                         "--auto", no_index, static_cast<double>(sp.train_samples + sp.validation_samples));
  const CreepData cd = creep_data(raw, o);

  StructureSearch ss;
  ss.validation_blocks = sp.blocks;
  ss.train_samples = sp.train_samples;
  ss.validation_samples = sp.validation_samples;
  ss.records_have_holds = cd.holds;

  // Progress: every fit one share (the stages' sizes are known up front; the final refit last).
  const std::size_t creep_fits = cd.uniform ? 1 + 1 + (cd.holds ? 2 : 0) : 0;
  const double total_fits = 8 + 2 + static_cast<double>(creep_fits) + 1;
  std::mutex progress_mutex;
  double fits_done = 0, shown = 0;
  auto progress_of = [&](double done_before) -> std::function<void(double)> {
    if (!o.progress) return {};
    return [&, done_before](double f) {
      std::lock_guard<std::mutex> lock(progress_mutex);
      const double at = std::min(1.0, (done_before + std::clamp(f, 0.0, 1.0)) / total_fits);
      if (at > shown) {
        shown = at;
        o.progress(at);
      }
    };
  };

  double z_offset = o.z_offset;  // the default candidate finds it, the others reuse it
  std::vector<std::optional<IdentifiedModel>> fits;  // per candidate: its training fit
  auto run_stage = [&](std::vector<StructureCandidate> stage) {
    const std::size_t first = ss.candidates.size();
    for (StructureCandidate& c : stage) ss.candidates.push_back(c);
    fits.resize(ss.candidates.size());
    auto work = [&](std::size_t k) {
      StructureCandidate& c = ss.candidates[k];
      IdentifySettings s = candidate_settings(o, c);
      s.z_offset = z_offset;
      s.progress = progress_of(fits_done + static_cast<double>(k - first));
      c.train_rms_um = c.validation_rms_um = std::numeric_limits<double>::quiet_NaN();
      try {
        IdentifiedModel m = identify_model(sp.train, s, data + ", training part", model_source);
        c.dead_zones_fitted = m.dead_zones;
        c.parameters = free_parameters(m.fit);
        c.train_rms_um = m.fit.report.rms_error;
        c.validation_rms_um = validation_rms(m, sp.train);
        c.well_conditioned = m.fit.report.well_conditioned;
        c.reason = unusable_reason(m);
        c.usable = c.reason.empty() && std::isfinite(c.validation_rms_um);
        if (c.reason.empty() && !c.usable) c.reason = "the held-out prediction is not finite";
        fits[k] = std::move(m);
      } catch (const std::exception& e) {  // a structure the data cannot take: its reason
        c.usable = false;
        c.reason = e.what();
      }
    };
    // Two at a time (the machine's cores); each fit is independent, so the result does not
    // depend on the order they finish in.
    const std::size_t n = stage.size();
    for (std::size_t k = 0; k < n; k += 2) {
      if (k + 1 < n) {
        std::exception_ptr err;
        std::thread other([&, k] {
          try {
            work(first + k + 1);
          } catch (...) {
            err = std::current_exception();
          }
        });
        work(first + k);
        other.join();
        if (err) std::rethrow_exception(err);
      } else {
        work(first + k);
      }
    }
    fits_done += static_cast<double>(n);
  };
  auto make = [](const char* stage, std::size_t plays, std::size_t dz, const std::string& layout, std::size_t creep,
                 const char* source) {
    StructureCandidate c;
    c.stage = stage;
    c.plays = plays;
    c.dead_zones = dz;
    c.layout = layout;
    c.creep = creep;
    c.creep_source = source;
    return c;
  };

  // The default first, alone: its fit finds the sensor offset the others reuse.
  run_stage({make("plays", 12, 3, "one-sided", 0, "joint")});
  if (fits[0] && std::isnan(z_offset)) z_offset = fits[0]->z_offset;
  std::size_t cur = 0;
  auto choose_from = [&](std::size_t first) {
    for (std::size_t k = first; k < ss.candidates.size(); ++k)
      if (better(ss.candidates[k], ss.candidates[cur])) cur = k;
  };
  {
    const std::size_t first = ss.candidates.size();
    // the layout with the plays (a record over -150..150 V needs the uniform one from the
    // start: the one-sided r_n = input max / 2 leaves half its range to a few plays)
    run_stage({make("plays", 12, 3, "uniform", 0, "joint"), make("plays", 8, 3, "one-sided", 0, "joint"),
               make("plays", 8, 3, "uniform", 0, "joint"), make("plays", 24, 3, "one-sided", 0, "joint"),
               make("plays", 24, 3, "uniform", 0, "joint"), make("plays", 48, 3, "one-sided", 0, "joint"),
               make("plays", 48, 3, "uniform", 0, "joint")});
    // in this order, each against the best so far
    choose_from(first);
  }
  {
    const StructureCandidate b = ss.candidates[cur];
    const std::size_t first = ss.candidates.size();
    std::vector<StructureCandidate> stage;
    for (std::size_t dz : {std::size_t{1}, std::size_t{6}})
      if (dz != b.dead_zones) stage.push_back(make("dead zones", b.plays, dz, b.layout, 0, "joint"));
    run_stage(stage);
    choose_from(first);
  }
  if (cd.uniform) {
    const StructureCandidate b = ss.candidates[cur];
    const std::size_t first = ss.candidates.size();
    std::vector<StructureCandidate> stage;
    stage.push_back(make("creep", b.plays, b.dead_zones, b.layout, 12, "joint"));
    if (b.plays != 12) stage.push_back(make("creep", b.plays, b.dead_zones, b.layout, b.plays, "joint"));
    if (cd.holds) {
      stage.push_back(make("creep", b.plays, b.dead_zones, b.layout, b.plays, "holds"));
      if (b.plays < 48) stage.push_back(make("creep", 48, b.dead_zones, b.layout, 48, "holds"));
    }
    if (b.plays == 12 && !cd.holds) stage.push_back(make("creep", 48, b.dead_zones, b.layout, 48, "joint"));
    run_stage(stage);
    choose_from(first);
  }

  ss.chosen = cur;
  const StructureCandidate& ch = ss.candidates[cur];
  const StructureCandidate& def = ss.candidates[0];
  auto rms = [](double v) { return text::number_text(v) + " um"; };
  if (!ch.usable) {
    std::string why;
    for (const StructureCandidate& c : ss.candidates) why += (why.empty() ? "" : "; ") + structure_text(c) + ": " + c.reason;
    throw std::runtime_error("identify --auto (" + data + "): no candidate structure gave a usable model (" + why + ")");
  }
  if (cur == 0) {
    ss.chosen_because = "no candidate validated better than the default structure (" + structure_text(def) + ", " +
                        rms(def.validation_rms_um) + " on the held-out parts) by the " +
                        text::number_text(100 * simpler_margin) + " % a structure with more parameters needs";
  } else if (!def.usable) {
    ss.chosen_because = "the default structure is not usable (" + def.reason + "); " + structure_text(ch) +
                        " validated best of the usable ones (" + rms(ch.validation_rms_um) + " on the held-out parts)";
  } else if (ch.parameters <= def.parameters) {
    ss.chosen_because = structure_text(ch) + " has fewer parameters than the default and validates within " +
                        text::number_text(100 * simpler_margin) + " % of it or better (" + rms(ch.validation_rms_um) +
                        " against " + rms(def.validation_rms_um) + " on the held-out parts)";
  } else {
    ss.chosen_because = structure_text(ch) + " validates " + rms(ch.validation_rms_um) + " on the held-out parts against the default's " +
                        rms(def.validation_rms_um) + " (" +
                        text::number_text(std::round(1000.0 * (1.0 - ch.validation_rms_um / def.validation_rms_um)) / 10.0) +
                        " % lower; of two structures the one with more parameters was kept only where it validated " +
                        text::number_text(100 * simpler_margin) + " % better)";
  }
  ss.validation_fit = fits[cur]->fit;
  ss.validation_z_offset = fits[cur]->z_offset;

  // The chosen structure on all the data (its own offset search, as a plain fit).
  IdentifySettings s = candidate_settings(o, ch);
  s.progress = progress_of(fits_done);
  IdentifiedModel out = identify_model(raw, s, data, model_source);
  if (const std::string why = unusable_reason(out); !why.empty())
    out.warnings.push_back("--auto: the chosen structure refitted on all the records is " + why);
  out.model.description = "identified by pihyst identify --auto (" + structure_text(ch) + ", --method " + o.method + ") from " + data;
  out.search = std::move(ss);
  if (o.progress) o.progress(1.0);
  return out;
}

}  // namespace pihyst::identify_tool
