// Structural checks of received samples: what every reader runs before a sample is delivered.
//
// Each returns std::nullopt for a valid sample, or a reason in words ("state has 12 floats, expected
// 165"). A sample that fails is dropped and counted by the bus, never delivered.
#pragma once

#include <optional>
#include <string>

#include "common/messages.h"

namespace pianola {

using Invalid = std::optional<std::string>;

template <class T>
Invalid validate(const T&) {
  return std::nullopt;
}

// A stream-start probe: a TransitionBatch with no job and no transitions. A Fast DDS writer sends
// one to each newly matched reader before its next batch (common/fastdds_backend.cpp says why);
// every reader drops it before validation, uncounted.
inline bool is_stream_probe(const TransitionBatch& b) { return b.job_id.empty() && b.transitions.empty(); }
template <class T>
bool is_stream_probe(const T&) {
  return false;
}

Invalid validate(const Note& n);
Invalid validate(const Song& s);
Invalid validate(const Clip& c);
Invalid validate(const Transition& t);
Invalid validate(const TransitionBatch& b);
Invalid validate(const EpisodeStats& e);
Invalid validate(const Tensor& t);
Invalid validate(const PolicyWeights& w);
Invalid validate(const CheckpointManifest& m);
Invalid validate(const CheckpointChunk& c);
Invalid validate(const LeaseGrant& g);
Invalid validate(const JobSpec& j);
Invalid validate(const LabelledSteps& s);
Invalid validate(const DatasetAck& a);
Invalid validate(const ExpertVerdict& v);
Invalid validate(const QueueSubmission& q);

}  // namespace pianola
