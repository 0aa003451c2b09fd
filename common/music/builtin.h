// Songs generated in code, so the local fleet (`pianola up`), benchmarks and tests need no files.
// Every song is public-domain material (scales, chords, a folk tune) written out note by note.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "common/messages.h"

namespace pianola::music {

// A stable content id for a song: hex of a 64-bit FNV-1a hash over its notes (pitch, velocity,
// onset and offset in microseconds), sustain events and stretch. Title and source do not count,
// so the same music loaded from two places has one id.
std::string song_content_id(const Song& song);

// The built-in set, in a fixed order. Sources are "builtin:NAME"; stretch is `stretch`.
std::vector<Song> builtin_songs(double stretch = 1.25);

// The built-in song called `name` (its title), or std::nullopt.
std::optional<Song> find_builtin_song(const std::string& name, double stretch = 1.25);

}  // namespace pianola::music
