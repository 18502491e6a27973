// iio-sim: an IIO device simulator. Serves one IIO context over iiod's network protocol
// (libiio 0.24) on 127.0.0.1: a D/A and an A/D with the simulated plant (SimPlant, the
// one ffctl's "sim" backend runs in process) between them, so that ffctl with
// backend.kind = "iio" drives a separate process through the real libiio client:
//   iio-sim --config configs/iio-sim.toml &          # 127.0.0.1:30431
//   iio_info -u ip:127.0.0.1                         # its devices, channels, scale, offset
//   ffctl --config configs/iio-sim.toml --duration 2 --summary json
// It reads [backend.sim] (the plant) and loop.rate_hz (its period) from the file, and
// serves until SIGINT or SIGTERM (exit 0). --port 0 takes a free port and prints it. A file
// with [[axis]] tables gets a channel pair per axis, each axis's plant between them.
#include <signal.h>

#include <cstdint>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "cli_values.hpp"
#include "iiod_server.hpp"
#include "pihyst/ffctl/ffctl_config.hpp"
#include "pihyst/text/number_text.hpp"
#include "plant_device.hpp"

namespace {

volatile sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"iio-sim: the simulated piezo plant behind a D/A and an A/D, served over iiod's protocol (libiio)"};
  std::string config_path;
  int port = 30431;
  long long stall_after = 0;
  app.add_option("--port", port, "TCP port on 127.0.0.1 (iiod's is 30431; 0: a free one, printed)")
      ->check(pihyst::app::integer_in<int>(0, 65535));
  app.add_option("--config", config_path,
                 "an ffctl configuration: [backend.sim] is the plant, loop.rate_hz its period (default: the embedded "
                 "configs/sim.toml plant at 1 kHz)");
  app.add_option("--stall-after", stall_after,
                 "stop answering A/D reads after this many samples of a session (the host then times out); 0: never")
      ->check(pihyst::app::integer_in<long long>(0, 1LL << 40));
  pihyst::app::refuse_options_as_values(app);
  CLI11_PARSE(app, argc, argv);

  try {
    pihyst::ffctl::FfctlConfig cfg =
        config_path.empty() ? pihyst::ffctl::embedded_default_config() : pihyst::ffctl::load_ffctl_config(config_path);
    if (config_path.empty()) cfg.loop.rate_hz = 1000.0;
    // One plant per axis of an [[axis]] file ([axis.backend.sim]), else the file's one.
    std::vector<pihyst::iio_sim::PlantAxis> axes;
    if (cfg.axes.size() > 1) {
      if (!cfg.sim_coupling.empty())
        throw pihyst::driver::DriverError("backend.sim.coupling in " + config_path +
                                          ": iio-sim serves each axis's plant on its own channels (uncoupled); the coupled "
                                          "stage runs in ffctl with backend.kind = \"sim\"");
      for (std::size_t i = 0; i < cfg.axes.size(); ++i) {
        const auto& a = cfg.axes[i];
        // plant i sits between voltage i of each device: an axis mapped elsewhere would be cross-wired
        if (cfg.backend == pihyst::ffctl::BackendKind::iio &&
            (a.iio.output_channel != static_cast<int>(i) || a.iio.input_channel != static_cast<int>(i)))
          throw pihyst::driver::DriverError("axis[" + std::to_string(i) + "].backend.iio: output_channel " +
                                            std::to_string(a.iio.output_channel) + ", input_channel " +
                                            std::to_string(a.iio.input_channel) + ": iio-sim serves axis " + std::to_string(i) +
                                            "'s plant on voltage" + std::to_string(i) + " of each device (give channel " +
                                            std::to_string(i) + " for both)");
        axes.push_back({a.sim, a.sim.sensor_min_um, a.sim.sensor_max_um});
      }
    } else {
      axes.push_back({cfg.sim, cfg.sim.sensor_min_um, cfg.sim.sensor_max_um});
    }
    for (std::size_t i = 0; i < axes.size(); ++i)
      if (axes[i].sim.dac_bits != 16)
        throw pihyst::driver::DriverError((axes.size() > 1 ? "axis[" + std::to_string(i) + "]." : std::string()) +
                                          "backend.sim.dac_bits = " + std::to_string(axes[i].sim.dac_bits) +
                                          ": must be 16, iio-sim's D/A (le:u16)");
    pihyst::iio_sim::PlantDevices dev(axes, 1.0 / cfg.loop.rate_hz);
    pihyst::iio_sim::IiodServer server(dev, static_cast<std::uint64_t>(stall_after));
    server.set_sampling_frequency(cfg.loop.rate_hz);

    struct sigaction sa {};
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = 0;  // no SA_RESTART: poll() returns EINTR
    sigaction(SIGINT, &sa, nullptr);
    sigaction(SIGTERM, &sa, nullptr);
    signal(SIGPIPE, SIG_IGN);

    const int bound = server.listen_on(port);
    using pihyst::text::number_text;
    std::string map;
    for (std::size_t a = 0; a < dev.axes(); ++a) {
      const auto& sim = axes[a].sim;
      map += (a ? "; " : "") + std::string(dev.axes() > 1 ? "axis " + cfg.axes[a].name + ": " : "") + "pihyst-dac voltage" +
             std::to_string(a) + ": 16 bits over [" + number_text(dev.dac[a].v_min) + ", " + number_text(dev.dac[a].v_max) +
             "] V; pihyst-adc voltage" + std::to_string(a) + ": 16 bits over [0, 10] V = [" + number_text(axes[a].sensor_min_um) +
             ", " + number_text(axes[a].sensor_max_um) + "] um, input_um_per_v = " + number_text(dev.um_per_v(a)) +
             ", input_um_offset = " + number_text(dev.um_offset(a)) + ", seed " + std::to_string(sim.seed);
    }
    std::cerr << "iio-sim: listening on 127.0.0.1:" << bound << " (" << map << "; " << number_text(cfg.loop.rate_hz) << " Hz)"
              << std::endl;
    while (!g_stop) server.step(100);
    std::cerr << "iio-sim: " << server.connections << " connections, " << server.commands << " commands ("
              << server.refused << " refused), " << dev.dac_samples << " D/A samples, " << dev.adc_samples
              << " A/D samples (" << dev.saturated << " saturated), stopped by signal" << std::endl;
  } catch (const std::exception& e) {
    std::cerr << "iio-sim: " << e.what() << std::endl;
    return 2;
  }
  return 0;
}
