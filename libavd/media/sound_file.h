// WAV/FLAC (and the other formats libsndfile knows) read and written through libsndfile.
#pragma once

#include <filesystem>

#include "libavd/media/types.h"

namespace avd::media {

enum class SoundFormat { kWavPcm16, kWavPcm24, kWavFloat, kFlac16, kFlac24 };

// Reads the whole file as float; t0_s is 0 (these files have no clock of their own).
AudioBuffer ReadSoundFile(const std::filesystem::path& path);

// Writes `audio` (t0_s is not stored) through a temporary file renamed into place.
void WriteSoundFile(const std::filesystem::path& path, const AudioBuffer& audio,
                    SoundFormat format);

}  // namespace avd::media
