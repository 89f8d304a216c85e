// SPDX-License-Identifier: MIT
// The potential-source search moved beside the beamformer it suppresses: beam/potential.hpp. This forwarder keeps
// track/tracker.hpp building until its include names beam/potential.hpp; then it goes.
#pragma once

#include "earshot/beam/potential.hpp"
