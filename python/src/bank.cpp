// pihyst.Bank: a CompensatorBank (include/pihyst/compensator_bank.hpp) for numpy frames.
// The two kinds as the C++ bank has them: a list of Models (one per channel, all of the
// same plays and dead zones) or one Model and a channel count (one shared model). step()
// and plan() release the GIL; a mutex of the binding's own keeps two Python threads from
// stepping one bank at once (the bank itself takes no lock).
#include <memory>
#include <mutex>
#include <variant>

#include "bindings.hpp"
#include "pihyst/compensator_bank.hpp"
#include "pihyst/text/error_text.hpp"

namespace pihyst::python {

namespace {

// 12 x 4 runs loops of compile-time length (the C API's small capacity); larger models
// up to 128 x 8; a rate law one Compensator per channel (the bank's general path).
using SmallBank = pihyst::CompensatorBank<double, 12, 4>;
using LargeBank = pihyst::CompensatorBank<double, 128, 8>;
using RateBank = pihyst::CompensatorBank<double, 128, 8, pihyst::AffineLaw<double, 128>>;
using AnyBank = std::variant<std::monostate, SmallBank, LargeBank, RateBank>;

using FrameArray = nb::ndarray<const double, nb::ndim<2>, nb::device::cpu>;

std::string count_text(std::size_t n, const char* what) { return std::to_string(n) + " " + what; }

}  // namespace

class PyBank {
 public:
  PyBank(nb::handle models, std::optional<std::size_t> channels, const std::string& method,
         std::optional<double> sample_period)
      : method_(method_of(method)) {
    if (method_ != pihyst::Method::singularity_free && method_ != pihyst::Method::classical)
      throw BindingError("method: '" + method + "': a bank runs 'singularity-free' or 'classical'", "method");
    Model one;
    if (nb::try_cast<Model>(models, one)) {
      if (!channels)
        throw BindingError("channels: one shared Model needs the channel count (Bank(model, channels))", "channels");
      shared_ = true;
      files_.push_back(std::move(one.file));
      c_ = *channels;
    } else {
      if (!nb::isinstance<nb::sequence>(models) || nb::isinstance<nb::str>(models))
        throw nb::type_error("models: expected a list of pihyst.Model (per-channel models) or one pihyst.Model");
      for (nb::handle h : models) {
        Model m;
        if (!nb::try_cast<Model>(h, m))
          throw nb::type_error(("models[" + std::to_string(files_.size()) + "]: expected a pihyst.Model, got " +
                                std::string(nb::type_name(h.type()).c_str()))
                                   .c_str());
        files_.push_back(std::move(m.file));
      }
      c_ = files_.size();
      if (channels && *channels != c_)
        throw BindingError("channels: " + std::to_string(*channels) + " given with " + count_text(c_, "models") +
                               " (per-channel models: one Model per channel)",
                           "channels", pihyst::no_index, static_cast<double>(*channels));
    }
    if (c_ == 0) throw BindingError("channels: 0: a bank has at least one channel", "channels", pihyst::no_index, 0.0);
    if (c_ > pihyst::max_bank_channels)
      throw BindingError("channels: " + std::to_string(c_) + ": at most " + std::to_string(pihyst::max_bank_channels),
                         "channels", pihyst::max_bank_channels, static_cast<double>(c_));
    const io::ModelFile& f0 = files_[0];
    const std::size_t n = f0.play_weights.size(), m = f0.dz_weights.size();
    for (std::size_t c = 1; c < files_.size(); ++c) {
      const io::ModelFile& f = files_[c];
      if (f.play_weights.size() != n)
        throw BindingError("models[" + std::to_string(c) + "]: play.weights: " + count_text(f.play_weights.size(), "plays") +
                               ", models[0] has " + std::to_string(n),
                           "play.weights", c, static_cast<double>(f.play_weights.size()));
      if (f.dz_weights.size() != m)
        throw BindingError("models[" + std::to_string(c) + "]: dead_zone.weights: " +
                               count_text(f.dz_weights.size(), "dead zones") + ", models[0] has " + std::to_string(m),
                           "dead_zone.weights", c, static_cast<double>(f.dz_weights.size()));
      if (f.rate_dependent() != f0.rate_dependent())
        throw BindingError("models[" + std::to_string(c) + "]: play.rate_slopes: " +
                               (f.rate_dependent() ? "a rate law, models[0] has none" : "no rate law, models[0] has one"),
                           "play.rate_slopes", c);
    }
    // step(z) takes no rate: a law on an external rate would stay at its initial rate
    for (std::size_t c = 0; c < files_.size(); ++c)
      if (files_[c].rate_dependent() && files_[c].rate.source == RateSource::external)
        throw BindingError("models[" + std::to_string(c) + "]: rate.source = \"external\": a bank steps on set-points alone "
                           "(no rate argument); use \"desired_output\" or \"input\", or pihyst.Compensator",
                           "rate.source", c);
    if (n > 128) throw BindingError("play.weights: " + count_text(n, "plays") + ", a bank holds at most 128", "play.weights",
                                    pihyst::no_index, static_cast<double>(n));
    if (m > 8)
      throw BindingError("dead_zone.weights: " + count_text(m, "dead zones") + ", a bank holds at most 8",
                         "dead_zone.weights", pihyst::no_index, static_cast<double>(m));
    for (const io::ModelFile& f : files_) params_.push_back(f.rate_params(run_period(f, nb::none(), sample_period)));
    opt_ = f0.compensator_options(method_);
    kind_ = f0.rate_dependent() ? 3 : (n <= 12 && m <= 4 ? 1 : 2);
    bank_ = make_bank();
    x_.assign(c_, 0.0);
    flags_.assign(c_, 0u);
  }

  // One frame: z (C) -> x (C); the frame's flags in flags.
  OutArray<double> step(nb::handle z_obj) {
    const InArray za = as_array(z_obj, "z");
    check_frame(za.shape(0), "z");
    std::vector<double> z = to_vector(za), x(c_);
    {
      nb::gil_scoped_release release;
      std::lock_guard<std::mutex> lock(mutex_);
      step_into(bank_, z.data(), x.data(), flags_.data());
    }
    return to_numpy(std::move(x));
  }

  // T frames (a T x C array) through a fresh bank (this one's step() state is left alone):
  // the T x C inputs, and with flags=True also the T x C flags.
  nb::object plan(nb::handle z_obj, bool flags) const {
    FrameArray za;
    if (!nb::try_cast<FrameArray>(z_obj, za, false))
      throw nb::type_error("Z: expected a 2-D float64 numpy array of T frames x C channels (numpy.asarray(Z, dtype=float))");
    check_frame(za.shape(1), "Z");
    const std::size_t T = za.shape(0);
    std::vector<double> z(T * c_);
    auto view = za.view();
    for (std::size_t t = 0; t < T; ++t)
      for (std::size_t c = 0; c < c_; ++c) z[t * c_ + c] = view(t, c);
    auto* x = new std::vector<double>(T * c_);
    nb::capsule x_owner(x, [](void* p) noexcept { delete static_cast<std::vector<double>*>(p); });
    auto* fl = new std::vector<std::uint32_t>(T * c_);
    nb::capsule f_owner(fl, [](void* p) noexcept { delete static_cast<std::vector<std::uint32_t>*>(p); });
    {
      nb::gil_scoped_release release;
      AnyBank fresh = make_bank();
      for (std::size_t t = 0; t < T; ++t) step_into(fresh, z.data() + t * c_, x->data() + t * c_, fl->data() + t * c_);
    }
    nb::object xs = nb::cast(nb::ndarray<nb::numpy, double, nb::ndim<2>>(x->data(), {T, c_}, x_owner));
    if (!flags) return xs;
    nb::object fs = nb::cast(nb::ndarray<nb::numpy, std::uint32_t, nb::ndim<2>>(fl->data(), {T, c_}, f_owner));
    return nb::make_tuple(xs, fs);
  }

  void reset() {
    nb::gil_scoped_release release;
    std::lock_guard<std::mutex> lock(mutex_);
    std::visit(
        [](auto& b) {
          if constexpr (!std::is_same_v<std::decay_t<decltype(b)>, std::monostate>) b.reset();
        },
        bank_);
    std::fill(flags_.begin(), flags_.end(), 0u);
  }

  OutArray<std::uint32_t> flags() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return to_numpy(flags_);
  }
  std::size_t channels() const { return c_; }
  bool shared() const { return shared_; }
  bool lanes() const {
    return std::visit(
        [](const auto& b) {
          if constexpr (std::is_same_v<std::decay_t<decltype(b)>, std::monostate>)
            return false;
          else
            return b.lanes();
        },
        bank_);
  }
  std::size_t plays() const { return files_[0].play_weights.size(); }
  std::size_t dead_zones() const { return files_[0].dz_weights.size(); }
  std::string method() const { return pihyst::method_name(method_); }

 private:
  void check_frame(std::size_t got, const char* name) const {
    if (got != c_)
      throw BindingError(std::string(name) + ": a frame of " + count_text(got, "channels") + ", the bank has " +
                             std::to_string(c_),
                         name, c_, static_cast<double>(got));
  }

  template <class Bank>
  AnyBank configured() const {
    AnyBank any(std::in_place_type<Bank>);
    Bank& b = std::get<Bank>(any);
    const pihyst::Error e = shared_ ? b.configure_shared(params_[0], c_, opt_)
                                    : b.configure(pihyst::Span<const pihyst::RateModelParams<double>>(params_), opt_);
    if (e) {
      const std::string who = shared_ ? std::string("the shared model") : "models[" + std::to_string(e.axis) + "]";
      throw BindingError(who + ": " + pihyst::text::to_string(e) + " (method " + pihyst::method_name(method_) + ")",
                         e.field, e.index, e.value);
    }
    return any;
  }

  // Configuration (allocates; may throw: with the GIL released only from plan(), whose
  // models were configured once already in the constructor).
  AnyBank make_bank() const {
    if (kind_ == 1) return configured<SmallBank>();
    if (kind_ == 2) return configured<LargeBank>();
    return configured<RateBank>();
  }

  void step_into(AnyBank& any, const double* z, double* x, std::uint32_t* f) const noexcept {
    std::visit(
        [&](auto& b) {
          if constexpr (!std::is_same_v<std::decay_t<decltype(b)>, std::monostate>)
            (void)b.step(pihyst::Span<const double>(z, c_), pihyst::Span<double>(x, c_),
                         pihyst::Span<std::uint32_t>(f, c_));
        },
        any);
  }

  pihyst::Method method_;
  bool shared_ = false;
  int kind_ = 0;
  std::size_t c_ = 0;
  std::vector<io::ModelFile> files_;
  std::vector<pihyst::RateModelParams<double>> params_;
  pihyst::CompensatorOptions<double> opt_{};
  AnyBank bank_;
  std::vector<double> x_;
  std::vector<std::uint32_t> flags_;
  mutable std::mutex mutex_;
};

void bind_bank(nb::module_& m) {
  nb::class_<PyBank>(m, "Bank",
                     "A bank of C compensators stepped one frame at a time (deformable mirrors; docs/python.md):\n"
                     "per-channel models, or one shared model and only the states per channel.")
      .def(nb::init<nb::handle, std::optional<std::size_t>, const std::string&, std::optional<double>>(), "models"_a,
           "channels"_a = nb::none(), "method"_a = "singularity-free", "sample_period"_a = nb::none(),
           nb::sig("def __init__(self, models: typing.Sequence[Model] | Model, channels: int | None = None, "
                   "method: str = 'singularity-free', sample_period: float | None = None) -> None"),
           "Bank([model_0, ..., model_C-1]): one model per channel (all of the same plays and dead zones);\n"
           "Bank(model, channels): one shared model. `method` 'singularity-free' (default) or 'classical';\n"
           "`sample_period` (s) for models with creep. Channel c computes what Compensator(models[c], method)\n"
           "computes. Bad input (models of different sizes, channels 0 or above the maximum, a model the\n"
           "compensator refuses) raises pihyst.Error naming the field.")
      .def("step", &PyBank::step, "z"_a,
           nb::sig("def step(self, z: numpy.typing.NDArray[numpy.float64]) -> numpy.typing.NDArray[numpy.float64]"),
           "One frame: C set-points z (um) -> C inputs x (V); the frame's flags in `flags`. A non-finite z[c]\n"
           "holds channel c's input and flags it STEP_REJECTED; the others run. A frame of another length\n"
           "raises pihyst.Error (field 'z'). The GIL is released.")
      .def("plan", &PyBank::plan, "Z"_a, "flags"_a = false,
           nb::sig("def plan(self, Z: numpy.typing.NDArray[numpy.float64], flags: bool = False) -> "
                   "numpy.typing.NDArray[numpy.float64] | tuple[numpy.typing.NDArray[numpy.float64], "
                   "numpy.typing.NDArray[numpy.uint32]]"),
           "T frames at once: Z (T x C) -> X (T x C), stepped by a fresh bank from the initial states (this\n"
           "bank's step() state is left alone, as Compensator.plan). flags=True: returns (X, F), F the T x C\n"
           "step flags. The GIL is released.")
      .def("reset", &PyBank::reset, "Every channel back to its initial state.")
      .def_prop_ro("flags", &PyBank::flags, nb::rv_policy::automatic, "The last step()'s per-channel flags (uint32 array of pihyst.STEP_* bits).")
      .def_prop_ro("channels", &PyBank::channels, "C, the number of channels.")
      .def_prop_ro("shared", &PyBank::shared, "True for one shared model, False for per-channel models.")
      .def_prop_ro("lanes", &PyBank::lanes,
                   "True where the lane-parallel path runs (constant law, no creep), False for one compensator per channel.")
      .def_prop_ro("plays", &PyBank::plays, "n, the plays of every channel's model.")
      .def_prop_ro("dead_zones", &PyBank::dead_zones, "m, the dead zones of every channel's model.")
      .def_prop_ro("method", &PyBank::method, "'singularity-free' or 'classical'.")
      .def("__len__", &PyBank::channels, "C.")
      .def("__repr__", [](const PyBank& b) {
        return "pihyst.Bank(" + std::to_string(b.channels()) + " channels, " + (b.shared() ? "shared model" : "per-channel models") +
               ", " + b.method() + ")";
      });
  m.attr("MAX_BANK_CHANNELS") = pihyst::max_bank_channels;
}

}  // namespace pihyst::python
