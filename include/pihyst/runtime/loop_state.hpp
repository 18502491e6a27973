#pragma once
// The loop's states and the faults that latch it (ControlLoop, LoopStats).
#include <cstdint>

namespace pihyst::runtime {

enum class LoopState : std::uint8_t { running, disarmed, faulted, stopping, stopped };
const char* loop_state_name(LoopState s) noexcept;

enum class FaultCode : std::uint8_t {
  none,
  setpoint_not_finite,
  command_not_finite,
  reading_not_finite,
  sensor_timeout,
  read_error,
  write_error,
  dac_readback_mismatch,
};
const char* fault_code_name(FaultCode c) noexcept;

}  // namespace pihyst::runtime
