// SPDX-License-Identifier: MIT
// Shared by the separated-stream tests (tests/golden/test_separate.cpp, tests/integration/test_recognise.cpp):
// the scenes of two talkers saying different commands at once in a room, and of one talker next to a fan.
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

namespace earshot::test {

/// Commands of the recogniser's grammar (docs/ACCURACY.md "Separated streams").
inline const char* command_grammar() {
  return "#JSGF V1.0;\n"
         "grammar robot;\n"
         "public <cmd> = <verb> <obj>;\n"
         "<verb> = turn | go | stop | look | come | bring | open | close;\n"
         "<obj> = left | right | here | back | forward | the door | the window | the cup | to the kitchen | up | "
         "down;\n";
}

struct talker {
  std::string text, voice;
  double azimuth_deg, distance_m, start_s;
};

struct room_case {
  std::string name;
  double rt60_s;
  std::uint64_t seed;
  std::vector<talker> talkers;
  bool fan = false;  ///< a fan 5 dB below the (one) talker at the microphones
  double duration_s = 3.0;
};

/// The scene text: talkers at 1.5 m, elevation 0, equal level (-20 dB at 1 m), SNR 30 dB sensor noise.
inline std::string room_scene(const room_case& c) {
  char head[512];
  std::snprintf(head, sizeof head,
                "scene{\n duration: %g\n seed: %llu\n snr_db: 30\n"
                " room{ size_x: 6 size_y: 5 size_z: 3 rt60: %g array_x: 2.8 array_y: 2.3 array_z: 1.2 }\n",
                c.duration_s, static_cast<unsigned long long>(c.seed), c.rt60_s);
  std::string s = head;
  int id = 1;
  for (const auto& t : c.talkers) {
    char line[512];
    std::snprintf(line, sizeof line,
                  " source_%d{ signal: tts voice: %s text: \"%s\" level_db: -20 start_s: %g"
                  " position_1{ azimuth: %g elevation: 0 distance: %g } }\n",
                  id++, t.voice.c_str(), t.text.c_str(), t.start_s, t.azimuth_deg, t.distance_m);
    s += line;
  }
  if (c.fan) {
    char line[256];
    // A fan's level relative to the talker at the microphones is set in the test from the truth's mic_level_db;
    // -25 dB at 1 m, 1.2 m away, puts it about 5 dB below a -20 dB talker at 1.5 m.
    std::snprintf(
        line, sizeof line,
        " source_%d{ signal: fan role: noise level_db: -25 position_1{ azimuth: %g elevation: -20 distance: 1.2 } }\n",
        id++, c.talkers.front().azimuth_deg + 100.0);
    s += line;
  }
  return s + "}\n";
}

/// Several rooms: RT60 0.3-0.5 s, two talkers 60-90 degrees apart saying different commands at once.
inline std::vector<room_case> two_talker_cases() {
  return {
      {"rt03_60deg", 0.3, 31, {{"turn left", "en-us", 20, 1.5, 0.4}, {"bring the cup", "en-gb+f3", 80, 1.5, 0.4}}},
      {"rt04_75deg", 0.4, 32, {{"open the door", "en-us", -30, 1.5, 0.4}, {"go back", "en-gb+f3", 45, 1.5, 0.4}}},
      {"rt05_90deg", 0.5, 33, {{"close the window", "en-us", 110, 1.5, 0.4}, {"look up", "en-gb+f3", -160, 1.5, 0.4}}},
      {"rt05_60deg", 0.5, 34, {{"come here", "en-gb+f3", 0, 1.5, 0.4}, {"stop right", "en-us", 60, 1.5, 0.4}}},
      {"rt04_90deg",
       0.4,
       35,
       {{"go to the kitchen", "en-us", 150, 1.5, 0.4}, {"turn right", "en-gb+f3", -120, 1.5, 0.4}}},
      {"rt03_80deg", 0.3, 36, {{"bring the cup", "en-gb+f3", -60, 1.5, 0.4}, {"look down", "en-us", 20, 1.5, 0.4}}},
  };
}

}  // namespace earshot::test
