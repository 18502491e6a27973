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
#include "pihyst/offline/trajectory_tools.hpp"
#include "pihyst/text/number_text.hpp"
#include "pihyst/text/sample_period.hpp"

namespace pihyst::identify_tool {
namespace {

namespace id = pihyst::identify;

std::string structure_text(const StructureCandidate& c) {
  std::string s = std::to_string(c.plays) + " plays, " + std::to_string(c.dead_zones) + " dead zones, " + c.layout;
  s += c.creep == 0 ? ", no creep" : ", creep " + std::to_string(c.creep) + " (" + c.creep_source + ")";
  if (c.start == "unknown") s += ", start unknown";
  return s;
}

// The records with their held-out blocks marked (the fit leaves them out), and the blocks.
struct Split {
  std::vector<id::Record> train;
  std::vector<std::vector<std::pair<std::size_t, std::size_t>>> blocks;
  std::size_t train_samples = 0, validation_samples = 0;
};

// The blocks cut each record's part from counted_from[r] on (the samples whose errors count).
Split split_records(const std::vector<id::Record>& raw, const std::vector<std::size_t>& counted_from) {
  Split sp;
  for (std::size_t k = 0; k < raw.size(); ++k) {
    const id::Record& r = raw[k];
    const std::size_t at = k < counted_from.size() ? std::min(counted_from[k], r.x.size()) : 0;
    id::Record t = r;
    t.held_out.assign(r.x.size(), 0);
    sp.blocks.push_back(holdout_blocks(r.x.size() - at));
    for (auto& [from, to] : sp.blocks.back()) {
      from += at, to += at;
      for (std::size_t i = from; i < to; ++i) t.held_out[i] = 1;
      sp.validation_samples += to - from;
    }
    sp.train_samples += r.x.size() - at;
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
  s.start_unknown = c.start == "unknown";
  return s;
}

// A failed candidate's reason without what every candidate's says alike (the data's name)
// and without the advice of a plain fit (which --auto follows itself).
std::string short_reason(std::string why, const std::string& data) {
  const std::string prefix = "identify (" + data + ", training part): ";
  if (why.compare(0, prefix.size(), prefix) == 0) why.erase(0, prefix.size());
  for (const char* advice : {"; try other --plays", " (after with "})
    if (const std::size_t at = why.find(advice); at != std::string::npos && at > 0) why.erase(at);
  return why;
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

// rms of the model's error over the held-out samples (after each record's start-up and
// its validation_from), the whole record run from its start.
double validation_rms(const IdentifiedModel& m, const std::vector<id::Record>& train, const std::vector<std::size_t>& val_from) {
  double se = 0;
  std::size_t n = 0;
  for (std::size_t r = 0; r < train.size(); ++r) {
    id::Record rec = train[r];
    for (double& z : rec.z) z -= m.z_offset;
    const std::vector<double> zp = id::predict(m.fit, rec);
    const std::size_t from = std::max(r < m.starts.size() ? m.starts[r].fit_from : 0, val_from[r]);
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
  Split sp = split_records(raw, {});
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
  // The start search (structure_search.hpp): where a play as wide as any candidate's
  // largest (half the input span) has forgotten the start, in each record that starts at 0.
  bool start_search = false;
  Split whole;  // (the start search: the split over whole records, for a zero state it keeps)
  {
    double lo = HUGE_VAL, hi = -HUGE_VAL;
    for (const id::Record& r : raw)
      for (double x : r.x) lo = std::min(lo, x), hi = std::max(hi, x);
    if (!std::isnan(o.input_min)) lo = o.input_min;
    if (!std::isnan(o.input_max)) hi = o.input_max;
    const double r_wide = std::max((hi - lo) / 2.0, hi / 2.0);
    for (const id::Record& r : raw) {
      std::size_t from = 0;
      if (std::isnan(o.skip_start) && !r.x.empty() && r.x[0] == 0.0)
        if (const std::size_t i = offline::memory_wiped_at(r.x, r_wide); i < r.x.size()) {
          from = i;
          start_search = true;
        }
      ss.validation_from.push_back(from);
    }
    ss.start_handling = std::isnan(o.skip_start) ? "records' rule" : "given";
    if (start_search) {
      // the held-out blocks within the part that counts (a start-up a third of the
      // record long would otherwise take whole blocks), if it is long enough for them
      Split counted = split_records(raw, ss.validation_from);
      if (counted.train_samples >= min_train_samples && counted.validation_samples >= min_validation_samples) {
        whole = std::move(sp);
        sp = std::move(counted);
        ss.validation_blocks = sp.blocks;
        ss.train_samples = sp.train_samples;
        ss.validation_samples = sp.validation_samples;
      } else {
        start_search = false;
      }
    }
    if (!start_search) ss.validation_from.assign(raw.size(), 0);
  }
  // The creep's time constants (unless given): the default decades, less those longer
  // than the longest record's part that counts (a slower creep is a guess beyond the
  // records, and a fit on one cycle takes it for the loop's slope; at least the shortest).
  std::vector<double> creep_taus;
  if (cd.uniform && o.creep_time_constants.empty()) {
    double longest = 0, period = HUGE_VAL;
    for (std::size_t r = 0; r < raw.size(); ++r) {
      longest = std::max(longest, raw[r].t.back() - raw[r].t[std::min(ss.validation_from[r], raw[r].t.size() - 1)]);
      period = std::min(period, text::uniform_period(raw[r].t).period);
    }
    for (double tau : default_creep_time_constants)
      if (tau >= 5.0 * period && (tau <= longest || creep_taus.empty())) creep_taus.push_back(tau);
  }

  // Progress: every fit one share (the stages' sizes are known up front; the final refit last).
  const std::size_t creep_fits = cd.uniform ? 1 + 1 + (cd.holds ? 2 : 0) : 0;
  // (the neighbours' rounds are not known up front: counted as two fits, the bar holds still past them)
  const double total_fits = (start_search ? 2 : 0) + 8 + 2 + 2 + static_cast<double>(creep_fits) + 1;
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
      if (c.creep > 0 && o.creep_time_constants.empty()) s.creep_time_constants = creep_taus;
      s.z_offset = z_offset;
      s.progress = progress_of(fits_done + static_cast<double>(k - first));
      c.train_rms_um = c.validation_rms_um = std::numeric_limits<double>::quiet_NaN();
      try {
        IdentifiedModel m = identify_model(sp.train, s, data + ", training part", model_source);
        c.dead_zones_fitted = m.dead_zones;
        c.parameters = free_parameters(m.fit);
        c.train_rms_um = m.fit.report.rms_error;
        c.validation_rms_um = validation_rms(m, sp.train, ss.validation_from);
        c.well_conditioned = m.fit.report.well_conditioned;
        c.reason = unusable_reason(m);
        c.usable = c.reason.empty() && std::isfinite(c.validation_rms_um);
        if (c.reason.empty() && !c.usable) c.reason = "the held-out prediction is not finite";
        fits[k] = std::move(m);
      } catch (const std::exception& e) {  // a structure the data cannot take: its reason
        c.usable = false;
        c.reason = short_reason(e.what(), data);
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
  std::string start = "zero state";
  auto make = [&start](const char* stage, std::size_t plays, std::size_t dz, const std::string& layout, std::size_t creep,
                       const char* source) {
    StructureCandidate c;
    c.start = start;
    c.stage = stage;
    c.plays = plays;
    c.dead_zones = dz;
    c.layout = layout;
    c.creep = creep;
    c.creep_source = source;
    return c;
  };

  // The default first (with the start unknown beside it, for the start search): its fit
  // finds the sensor offset the others reuse.
  std::size_t def_at = 0;
  if (start_search) {
    StructureCandidate u = make("start", 12, 3, "one-sided", 0, "joint");
    u.start = "unknown";
    run_stage({make("start", 12, 3, "one-sided", 0, "joint"), u});
    const StructureCandidate &z = ss.candidates[0], &w = ss.candidates[1];
    const bool unknown = w.usable && (!z.usable || w.validation_rms_um < (1.0 - simpler_margin) * z.validation_rms_um);
    if (unknown) {
      start = "unknown";
      def_at = 1;
    }
    ss.start_handling = start;
    auto v = [](const StructureCandidate& c) { return c.usable ? text::number_text(c.validation_rms_um) + " um" : "not usable"; };
    ss.start_because = std::string(unknown ? "the start unknown" : "the start in the zero state") + " validates " +
                       v(unknown ? w : z) + " against " + v(unknown ? z : w) +
                       (unknown ? " with the zero state (more than " : " with it unknown (the unknown start needs ") +
                       text::number_text(100 * simpler_margin) + " % better" + (unknown ? ")" : " to be kept)") +
                       ", both counted from where the records' memory is wiped";
    if (!unknown) {
      // the zero state kept: the rest of the search (and the default again) on whole records
      sp = std::move(whole);
      ss.validation_blocks = sp.blocks;
      ss.train_samples = sp.train_samples;
      ss.validation_samples = sp.validation_samples;
      ss.validation_from.assign(raw.size(), 0);
      def_at = ss.candidates.size();
      run_stage({make("plays", 12, 3, "one-sided", 0, "joint")});
    }
  } else {
    run_stage({make("plays", 12, 3, "one-sided", 0, "joint")});
  }
  if (fits[def_at] && std::isnan(z_offset)) z_offset = fits[def_at]->z_offset;
  std::size_t cur = def_at;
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
  {
    // The neighbours of the best so far (the next plays up and down, the next dead zones,
    // the other layout) while one of them validates better: the stages above fix the plays
    // at 3 dead zones, and more dead zones may want more plays.
    static const std::size_t play_steps[] = {8, 12, 24, 48}, dz_steps[] = {1, 3, 6, 10};
    auto tried = [&](std::size_t plays, std::size_t dz, const std::string& layout) {
      for (const StructureCandidate& c : ss.candidates)
        if (c.creep == 0 && c.start == start && c.plays == plays && c.dead_zones == dz && c.layout == layout) return true;
      return false;
    };
    for (int round = 0; round < 4; ++round) {
      const StructureCandidate b = ss.candidates[cur];
      std::vector<StructureCandidate> stage;
      auto add = [&](std::size_t plays, std::size_t dz, const std::string& layout) {
        if (!tried(plays, dz, layout)) stage.push_back(make("neighbours", plays, dz, layout, 0, "joint"));
      };
      auto steps = [](const std::size_t* s, std::size_t n, std::size_t v, int d) -> std::size_t {
        const std::size_t* at = std::find(s, s + n, v);
        if (at == s + n) return 0;
        const std::ptrdiff_t k = (at - s) + d;
        return k < 0 || k >= static_cast<std::ptrdiff_t>(n) ? 0 : s[k];
      };
      for (int d : {-1, 1}) {
        if (const std::size_t p = steps(play_steps, 4, b.plays, d)) add(p, b.dead_zones, b.layout);
        if (const std::size_t z = steps(dz_steps, 4, b.dead_zones, d)) add(b.plays, z, b.layout);
      }
      add(b.plays, b.dead_zones, b.layout == "uniform" ? "one-sided" : "uniform");
      if (stage.empty()) break;
      const std::size_t first = ss.candidates.size(), before = cur;
      run_stage(stage);
      choose_from(first);
      if (cur == before) break;
    }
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

  // The chosen structure on all the data (its own offset search, as a plain fit). A refit
  // that is not usable (more data can move a creep past the plays) hands the choice to the
  // best usable candidate left, twice at most.
  IdentifiedModel out;
  std::string refit_note;
  for (int attempt = 0;; ++attempt) {
    if (!ss.candidates[cur].usable) break;
    IdentifySettings s = candidate_settings(o, ss.candidates[cur]);
    if (ss.candidates[cur].creep > 0 && o.creep_time_constants.empty()) s.creep_time_constants = creep_taus;
    s.no_hold_check = o.no_hold_check;  // a joint creep chosen: the hold check, as for a plain fit
    s.progress = progress_of(fits_done);
    out = identify_model(raw, s, data, model_source);
    const std::string why = unusable_reason(out);
    if (why.empty() || attempt == 2) {
      if (!why.empty()) out.warnings.push_back("--auto: the chosen structure refitted on all the records is " + why);
      break;
    }
    StructureCandidate& c = ss.candidates[cur];
    c.usable = false;
    c.reason = "refitted on all the records, " + why;
    refit_note += (refit_note.empty() ? "" : "; ") + structure_text(c) + " was chosen first, but " + c.reason;
    // the next best of the candidates scored as the chosen one was: from the default on (the
    // start search's pair before it was scored on another split, or with the other start)
    cur = def_at;
    for (std::size_t k = def_at; k < ss.candidates.size(); ++k)
      if (better(ss.candidates[k], ss.candidates[cur])) cur = k;
  }
  ss.chosen = cur;
  ss.default_at = def_at;
  const StructureCandidate& ch = ss.candidates[cur];
  const StructureCandidate& def = ss.candidates[def_at];
  auto rms = [](double v) { return text::number_text(v) + " um"; };
  if (!ch.usable) {
    std::string why;
    for (const StructureCandidate& c : ss.candidates) why += (why.empty() ? "" : "; ") + structure_text(c) + ": " + c.reason;
    throw std::runtime_error("identify --auto (" + data + "): no candidate structure gave a usable model (" + why + ")");
  }
  if (cur == def_at) {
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
  if (!refit_note.empty()) ss.chosen_because += " (" + refit_note + ")";
  ss.validation_fit = fits[cur]->fit;
  ss.validation_z_offset = fits[cur]->z_offset;
  out.model.description = "identified by pihyst identify --auto (" + structure_text(ch) + ", --method " + o.method + ") from " + data;
  out.search = std::move(ss);
  if (o.progress) o.progress(1.0);
  return out;
}

}  // namespace pihyst::identify_tool
