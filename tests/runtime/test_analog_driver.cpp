// The analog-channel driver (pihyst::daq) over a fake channel layer: code <-> volt <-> um
// scaling, saturation, the D/A range check, time-outs and a device lost mid-run, and no
// allocation per sample. Expected numbers are computed here from the channel's
// definition (volts = (code + offset) * scale), not by the driver.
#include <gtest/gtest.h>

#include <cmath>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "allocation_counter.hpp"
#include "pihyst/daq/analog_driver.hpp"
#include "pihyst/driver/config_error.hpp"

namespace {

using pihyst::daq::AnalogDriver;
using pihyst::daq::AnalogDriverConfig;
using pihyst::daq::AnalogFault;
using pihyst::daq::ChannelInfo;
using pihyst::daq::LayerStatus;
using pihyst::driver::IoStatus;

// A fake stack: what was written, and a script of what reads return.
struct FakeState {
  std::vector<std::int64_t> written;
  std::deque<std::pair<LayerStatus, std::int64_t>> reads;  // empty: timeout
  LayerStatus write_status = LayerStatus::ok;
  bool opened = false, started = false;
};

class FakeLayer final : public pihyst::daq::ChannelLayer {
 public:
  FakeLayer(FakeState& s, ChannelInfo out, ChannelInfo in) : s_(s), out_(std::move(out)), in_(std::move(in)) {
    s_.written.reserve(64);
  }
  void open() override { s_.opened = true; }
  void start() override { s_.started = true; }
  void stop() noexcept override { s_.started = false; }
  std::size_t axes() const noexcept override { return 1; }
  const ChannelInfo& output(std::size_t) const noexcept override { return out_; }
  const ChannelInfo& input(std::size_t) const noexcept override { return in_; }
  LayerStatus write_codes(const std::int64_t* codes) noexcept override {
    if (s_.write_status == LayerStatus::ok && s_.written.size() < s_.written.capacity()) s_.written.push_back(codes[0]);
    return s_.write_status;
  }
  LayerStatus read_codes(std::int64_t* codes) noexcept override {
    if (s_.reads.empty()) return LayerStatus::timeout;
    const auto r = s_.reads.front();
    s_.reads.pop_front();
    codes[0] = r.second;
    return r.first;
  }
  const char* kind() const noexcept override { return "fake"; }

 private:
  FakeState& s_;
  ChannelInfo out_, in_;
};

// A 16-bit unsigned D/A of 10000/65535 mV per code (0 .. 10 V) and a 16-bit signed A/D
// of 0.3 mV per code with an offset of 100 codes, as IIO states them.
ChannelInfo dac() { return {"fake-dac", "voltage0", pihyst::daq::scale_for_bits(16, false, 10.0 / 65535.0, 0.0)}; }
ChannelInfo adc() { return {"fake-adc", "voltage0", pihyst::daq::scale_for_bits(16, true, 0.3e-3, 100.0)}; }

AnalogDriverConfig config() {
  AnalogDriverConfig c;
  c.prefix = "backend.fake";
  c.axes[0].output_min_v = 0.0;
  c.axes[0].output_max_v = 10.0;
  c.axes[0].input_um_per_v = 3.0;
  c.axes[0].input_um_offset = -5.0;
  return c;
}

std::unique_ptr<AnalogDriver> make(FakeState& s, AnalogDriverConfig c = config()) {
  auto d = std::make_unique<AnalogDriver>(std::make_unique<FakeLayer>(s, dac(), adc()), std::move(c));
  d->configure(1e-3);
  d->activate();
  return d;
}

TEST(AnalogDriver, ScalesCommandsToTheNearestCode) {
  FakeState s;
  auto d = make(s);
  ASSERT_EQ(d->write({0, 5.0}), IoStatus::ok);
  ASSERT_EQ(d->write({0, 0.0}), IoStatus::ok);
  ASSERT_EQ(d->write({0, 10.0}), IoStatus::ok);
  ASSERT_EQ(d->write({0, 1.23456}), IoStatus::ok);
  ASSERT_EQ(s.written.size(), 4u);
  EXPECT_EQ(s.written[0], 32768);  // 5 V / (10/65535 V) = 32767.5 -> nearest even: 32768
  EXPECT_EQ(s.written[1], 0);
  EXPECT_EQ(s.written[2], 65535);
  EXPECT_EQ(s.written[3], std::lround(1.23456 * 6553.5));  // 8090.7 -> 8091
  EXPECT_EQ(d->counters().writes, 4u);
  EXPECT_EQ(d->counters().clamped_commands, 0u);
}

TEST(AnalogDriver, ScalesReadingsThroughOffsetScaleAndSensorGain) {
  FakeState s;
  s.reads = {{LayerStatus::ok, 1000}, {LayerStatus::ok, -100}, {LayerStatus::ok, 32767}, {LayerStatus::ok, -32768}};
  auto d = make(s);
  pihyst::driver::Reading r;
  ASSERT_EQ(d->read(0, r), IoStatus::ok);
  EXPECT_NEAR(r.position_um, (1000 + 100) * 0.3e-3 * 3.0 - 5.0, 1e-12);  // -4.01 um
  EXPECT_EQ(r.flags, 0u);
  EXPECT_GT(r.t_ns, 0);
  ASSERT_EQ(d->read(0, r), IoStatus::ok);
  EXPECT_NEAR(r.position_um, -5.0, 1e-12);  // 0 V
  ASSERT_EQ(d->read(0, r), IoStatus::ok);   // the A/D's top code: saturated
  EXPECT_NEAR(r.position_um, (32767 + 100) * 0.3e-3 * 3.0 - 5.0, 1e-12);
  EXPECT_TRUE(r.flags & pihyst::driver::reading_saturated);
  ASSERT_EQ(d->read(0, r), IoStatus::ok);   // and its bottom one
  EXPECT_TRUE(r.flags & pihyst::driver::reading_saturated);
  EXPECT_EQ(d->counters().saturated_readings, 2u);
  EXPECT_NEAR(d->input_step_um(0), 0.3e-3 * 3.0, 1e-15);
}

TEST(AnalogDriver, CommandsBeyondTheDacAreClampedAndCounted) {
  FakeState s;
  auto d = make(s);
  ASSERT_EQ(d->write({0, 10.01}), IoStatus::ok);
  ASSERT_EQ(d->write({0, -1.0}), IoStatus::ok);
  EXPECT_EQ(s.written[0], 65535);
  EXPECT_EQ(s.written[1], 0);
  EXPECT_EQ(d->counters().clamped_commands, 2u);
}

TEST(AnalogDriver, NonFiniteCommandWritesNothing) {
  FakeState s;
  auto d = make(s);
  EXPECT_EQ(d->write({0, std::nan("")}), IoStatus::error);
  EXPECT_TRUE(s.written.empty());
  EXPECT_EQ(d->counters().nonfinite_commands, 1u);
  EXPECT_EQ(d->fault(), AnalogFault::none);  // the loop's fault, not the device's
}

TEST(AnalogDriver, ReadTimeoutLatchesAFault) {
  FakeState s;
  s.reads = {{LayerStatus::ok, 0}};
  auto d = make(s);
  pihyst::driver::Reading r;
  ASSERT_EQ(d->read(0, r), IoStatus::ok);
  EXPECT_EQ(d->read(0, r), IoStatus::error);  // the script is empty: the layer times out
  EXPECT_EQ(d->fault(), AnalogFault::read_timeout);
  s.reads = {{LayerStatus::ok, 0}};
  EXPECT_EQ(d->read(0, r), IoStatus::error);  // latched: the stream may be out of step
  EXPECT_EQ(d->write({0, 1.0}), IoStatus::error);
  EXPECT_EQ(d->counters().read_timeouts, 1u);
  d->deactivate();
  d->activate();  // a new stream
  EXPECT_EQ(d->read(0, r), IoStatus::ok);
}

TEST(AnalogDriver, DeviceLostMidRunIsAFault) {
  FakeState s;
  s.reads = {{LayerStatus::ok, 0}, {LayerStatus::lost, 0}};
  auto d = make(s);
  pihyst::driver::Reading r;
  ASSERT_EQ(d->read(0, r), IoStatus::ok);
  ASSERT_EQ(d->write({0, 1.0}), IoStatus::ok);
  EXPECT_EQ(d->read(0, r), IoStatus::error);
  EXPECT_EQ(d->fault(), AnalogFault::device_lost);
  EXPECT_STREQ(pihyst::daq::analog_fault_name(d->fault()), "device_lost");
}

TEST(AnalogDriver, WriteToALostDeviceIsAFault) {
  FakeState s;
  auto d = make(s);
  s.write_status = LayerStatus::lost;
  EXPECT_EQ(d->write({0, 1.0}), IoStatus::error);
  EXPECT_EQ(d->fault(), AnalogFault::device_lost);
  EXPECT_EQ(d->counters().write_errors, 1u);
}

TEST(AnalogDriver, DisableOutputWritesZeroVolts) {
  FakeState s;
  auto d = make(s);
  ASSERT_EQ(d->disable_output(), IoStatus::ok);
  ASSERT_EQ(s.written.size(), 1u);
  EXPECT_EQ(s.written[0], 0);
}

TEST(AnalogDriver, OutputRangeBeyondTheDacIsRefused) {
  FakeState s;
  AnalogDriverConfig c = config();
  c.axes[0].output_max_v = 12.0;
  AnalogDriver d(std::make_unique<FakeLayer>(s, dac(), adc()), c);
  try {
    d.configure(1e-3);
    FAIL() << "a range beyond the D/A was accepted";
  } catch (const pihyst::driver::ConfigError& e) {
    EXPECT_EQ(e.field(), "backend.fake.output_max_v");
    EXPECT_NE(std::string(e.what()).find("fake-dac voltage0"), std::string::npos) << e.what();
  }
}

TEST(AnalogDriver, BadConfigurationNamesTheKey) {
  FakeState s;
  AnalogDriverConfig c = config();
  c.axes[0].input_um_per_v = 0.0;
  try {
    AnalogDriver d(std::make_unique<FakeLayer>(s, dac(), adc()), c);
    FAIL();
  } catch (const pihyst::driver::ConfigError& e) {
    EXPECT_EQ(e.field(), "backend.fake.input_um_per_v");
  }
  c = config();
  c.axes[0].output_max_v = c.axes[0].output_min_v;
  EXPECT_THROW(AnalogDriver(std::make_unique<FakeLayer>(s, dac(), adc()), c), pihyst::driver::ConfigError);
}

TEST(AnalogDriver, NotActiveBeforeActivate) {
  FakeState s;
  AnalogDriver d(std::make_unique<FakeLayer>(s, dac(), adc()), config());
  pihyst::driver::Reading r;
  EXPECT_EQ(d.read(0, r), IoStatus::not_active);
  EXPECT_EQ(d.write({0, 1.0}), IoStatus::not_active);
}

TEST(AnalogDriver, PerSampleCallsAllocateNothing) {
  FakeState s;
  for (int i = 0; i < 10; ++i) s.reads.push_back({LayerStatus::ok, i});
  auto d = make(s);
  pihyst::driver::Reading r;
  const long before = pihyst::test::g_allocations.load();
  for (int i = 0; i < 10; ++i) {
    (void)d->read(0, r);
    (void)d->write({0, 0.5 * i});
  }
  EXPECT_EQ(pihyst::test::g_allocations.load(), before);
}

// Comedi's calibration polynomials as the driver's linear scale: an NI-like 16-bit range of
// -10 ... 10 V. Input (to physical): v = c0 + c1 (code - origin); output (from physical):
// code = c0 + c1 (v - origin). Expected volts and codes are those polynomials evaluated here.
TEST(ChannelScale, FromComediPolynomials) {
  const double c0 = -10.002, c1 = 20.0 / 65535.0 * 1.0003, origin = 0.0;
  const pihyst::daq::ChannelScale in = pihyst::daq::scale_from_polynomial(c0, c1, origin, true, 65535);
  for (int code : {0, 1, 32768, 65535}) EXPECT_NEAR(in.volts(code), c0 + c1 * (code - origin), 1e-12) << code;
  const double d0 = 32767.3, d1 = 65535.0 / 20.0 * 0.9998, dorigin = 0.0;
  const pihyst::daq::ChannelScale out = pihyst::daq::scale_from_polynomial(d0, d1, dorigin, false, 65535);
  for (double v : {-9.5, -1.0, 0.0, 2.5, 9.9}) {
    bool clamped = true;
    EXPECT_EQ(out.code(v, clamped), std::llround(d0 + d1 * (v - dorigin))) << v;
    EXPECT_FALSE(clamped);
  }
  const pihyst::daq::ChannelScale shifted = pihyst::daq::scale_from_polynomial(c0, c1, 100.0, true, 65535);
  EXPECT_NEAR(shifted.volts(300), c0 + c1 * (300 - 100.0), 1e-12);
}

}  // namespace
