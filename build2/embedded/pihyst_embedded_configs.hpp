#pragma once
// Generated from configs/sim.toml and configs/models/sim-identified-rate.toml.
namespace pihyst::runtime::embedded {
inline constexpr const char* sim_toml = R"pihyst_embed(# ffctl on the simulated plant: the Section IV experiment of Tan et al. in simulation.
# Singularity-free compensator, 8 Hz triangle at 10 kHz. This file is also ffctl's
# embedded default (ffctl without --config). Every key is listed in README
# "ffctl configuration"; unknown keys are refused.

[model]
# The compensator's model, identified from the simulated plant's own records (input
# triangles at 1-8 Hz; `pihyst repro table2 --write-model`), not copied from its
# parameters: a rate-dependent model whose weights the loop recomputes every sample from
# the set-points' rate. At the 8 Hz triangle's rate S_0 < 0 (ill-conditioned).
# models/tan2009-sec3d.toml (the paper's static Section III-D parameters) also works.
file = "models/sim-identified-rate.toml"

[compensator]
method = "singularity-free"      # or "classical" (keeps the last invertible weights where S_0 <= 0); "preview" needs a static model (tan2009-sec3d)

[backend]
kind = "sim"

[backend.sim]
seed = 1
dac_bits = 16
dac_min_v = 0.0
dac_max_v = 10.0
amplifier_gain = 10.0
amplifier_min_v = 0.0
amplifier_max_v = 100.0
velocity_filter_s = 0.002        # low-pass of |dx/dt| feeding w_k(v) = alpha_k + beta_k v
dynamics = false                 # second-order actuator dynamics
natural_frequency_hz = 3000.0
damping_ratio = 0.3
sensor_resolution_um = 0.08      # Philtec RC12
sensor_noise_um = 0.02
adc_bits = 16
sensor_min_um = -5.0
sensor_max_um = 25.0

[backend.sim.fault]
kind = "none"                    # sensor_dropout, nan_reading, stuck_dac, late_samples, driver_error

[trajectory]
kind = "triangle"
frequency_hz = 8.0
z_min_um = 0.525                 # the identified model's major loop: z at 0 V after unloading ...
z_max_um = 15.368                # ... and at 10 V (Table I assumes the motion spans it)

[loop]
rate_hz = 10000.0
overrun_policy = "catch-up"      # or "skip": after an overrun realign to the next deadline (counted)
realtime = false                 # SCHED_FIFO (needs CAP_SYS_NICE)
priority = 50
lock_memory = false              # mlockall (needs CAP_IPC_LOCK)
cpu = -1                         # CPU affinity, -1: any
start_armed = true

[lcm]
enabled = true
# The live bus. udpm:// multicast needs a multicast route; see README "LCM".
url = ""                         # e.g. "udpm://239.255.76.67:7667?ttl=0"
log_file = ""                    # e.g. "out/ffctl.lcmlog" (or --lcm-log)
trace_channel = "PIHYST_TRACE"
status_channel = "PIHYST_STATUS"
command_channel = "PIHYST_COMMAND"
commands = false                 # accept arm/disarm/trajectory commands
batch_size = 100
ring_capacity = 65536
status_period_s = 0.5

[safety]
safe_output_v = 0.0
output_min_v = 0.0
output_max_v = 10.0
slew_rate_v_per_s = 10000.0
ramp_rate_v_per_s = 100.0
max_stop_s = 1.0                 # the stop ramp's bound: then the safe output, driver output off
sensor_timeout_s = 0.0005
)pihyst_embed";
inline constexpr const char* sim_model_path = "models/sim-identified-rate.toml";
inline constexpr const char* sim_model_toml = R"pihyst_embed(name = "table2-identified-rate"
description = "identified by pihyst repro table2 --seed 1 from the simulated plant's records (0-10 V input triangles at 1, 2, 4, 6, 8 Hz); rate law in the desired-output rate"

[play]
thresholds = [0.0, 0.050000000000000003, 0.10000000000000001, 0.20000000000000001, 0.40000000000000002, 0.80000000000000004, 1.2, 1.6000000000000001, 2.3999999999999999, 3.2000000000000002, 4.0, 5.0]
weights = [0.22692993642194922, 0.024529464455914411, 2.1480420766201851, -1.6035290482280828, 0.37255107774650303, 0.095544203352611684, 0.083663831446905534, 0.16888907599659111, 0.17830211453473652, 0.086009280877011235, 0.08319013080308961, -0.19583331421741473]
rate_slopes = [-0.0037024693940055611, 0.0037985148089763445, -0.00032720168116857272, 0.00025514280957573097, -1.0109828418351107e-05, -3.3152895764766713e-06, -3.8977157610524712e-05, 3.011698189472051e-05, -1.7002491962508954e-06, 8.9984103231690368e-06, -9.8111437767246819e-06, 8.205407054229843e-07]

[dead_zone]
thresholds = [0.0, 5.1199359121080334, 10.64142525306992]
weights = [1.0, -0.072725564436912915, 0.0026337291256843735]

[input]
min = 0.0
max = 10.0

[singularity_free]
c = 1.0
zero_tolerance = 1.4210854715202004e-14
loop_bottom = 0.0

[rate]
source = "desired_output"
sample_period = 0.0001
time_constant = 0.002
initial = 0.0
)pihyst_embed";
}
