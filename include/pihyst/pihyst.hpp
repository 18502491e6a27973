#pragma once
// Everything in pihyst::core (standard library only).
#include "pihyst/classical_inverse.hpp"
#include "pihyst/compensator.hpp"
#include "pihyst/conditioning.hpp"
#include "pihyst/dead_zone.hpp"
#include "pihyst/error.hpp"
#include "pihyst/model.hpp"
#include "pihyst/paper.hpp"
#include "pihyst/play_operator.hpp"
#include "pihyst/rate_dependent.hpp"
#include "pihyst/singularity_free.hpp"
#include "pihyst/span.hpp"
